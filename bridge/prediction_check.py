"""The check after each action: do the objects stand where the plan predicted them? The
observed world is the truth; a plan is followed further only while it matches its prediction."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Match:
    """The predicted objects matched to the observed ones, in the plan's order with the observed
    poses; or None and the reason they do not match."""

    objects: tuple | None
    reason: str = ""


def match_prediction(predicted, observed, tolerance_m: float) -> Match:
    """Each predicted (shape, pose) matched greedily, in the plan's order, to the nearest observed
    one not yet taken; no match when the counts differ or some object is off by more than
    `tolerance_m`."""
    observed = list(observed)
    if len(observed) != len(predicted):
        return Match(None, f"{len(observed)} objects seen, the plan expects {len(predicted)}")
    xy = np.array([[p.x_m, p.y_m] for _, p in observed])
    out, used, worst = [], set(), 0.0
    for _, pose in predicted:
        d = np.linalg.norm(xy - [pose.x_m, pose.y_m], axis=1)
        d[list(used)] = np.inf
        k = int(np.argmin(d))
        used.add(k)
        worst = max(worst, float(d[k]))
        out.append(observed[k])
    if worst > tolerance_m:
        return Match(None, f"an object is {worst * 1000:.0f} mm from its predicted pose")
    return Match(tuple(out))
