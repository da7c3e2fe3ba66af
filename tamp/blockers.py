"""Which objects stand in each object's way, and what follows for every plan.

From each robot pose an object is reached through its approach corridor (4.2.4); the objects
whose grown footprints meet it must all move first. Two facts follow, both true of every
sequence of actions from the arrangement asked about (an object's way is only ever blocked by
more objects, never by fewer, until one of its blockers moves):

- a set of objects each of which has, from every robot pose that reaches it, one of the set in
  its way never moves: none of them can be the first (`self_blocking`);
- an object needs at least as many manipulations of others before the arm reaches it as
  `prerequisite_moves` says, which the search's heuristic adds to its removal bound.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tamp.actions import ReachChecker
from tamp.geometry import Pose2, Shape

Blockers = tuple[tuple[int | None, ...], ...]
"""Per object j and robot pose r, the bitmask of the objects in j's way from r (bit k: object k),
or None where r never reaches j, whatever moves (out of reach, a board, cells no plan reveals)."""


def blocker_table(
    reach: ReachChecker,
    n_robot_poses: int,
    shapes: Sequence[Shape],
    poses: Sequence[Pose2],
    permanent_cells: np.ndarray,
    movable: Sequence[bool] | None = None,
) -> Blockers:
    """The `Blockers` of the objects at `poses`; `permanent_cells` are floor cells that stay in
    every approach's way (the possible target poses no plan reveals); `movable[j]` False: no
    robot pose grasps or pushes object j at its pose even with the shelf otherwise empty."""
    objects = list(zip(shapes, poses))
    table = []
    for j, (shape, pose) in enumerate(objects):
        if movable is not None and not movable[j]:
            table.append((None,) * n_robot_poses)
            continue
        # bit k of `low` is others[k]: object k below j, object k + 1 from j on
        ways = reach.in_the_way(shape, pose, objects[:j] + objects[j + 1 :], permanent_cells)
        table.append(tuple(None if low is None else (low & ((1 << j) - 1)) | (low >> j << (j + 1)) for low in ways))
    return tuple(table)


def self_blocking(blockers: Blockers) -> int:
    """The largest set of objects (a bitmask) of which none can move first: every robot pose
    either never reaches a member or has another member in its way. Found from all objects down,
    dropping any object some robot pose reaches past non-members only."""
    members = (1 << len(blockers)) - 1
    changed = True
    while changed:
        changed = False
        for j, row in enumerate(blockers):
            if members >> j & 1 and any(b is not None and not b & members for b in row):
                members &= ~(1 << j)
                changed = True
    return members


def prerequisite_moves(
    blockers: Blockers, weights: Sequence[float] | None = None
) -> tuple[int | None, ...] | tuple[float | None, ...]:
    """Per object j, a lower bound on the manipulations of other objects before the arm can reach
    it; None for an object that never moves (`self_blocking`). With `weights` (each object's least
    manipulation time), a lower bound on their time instead.

    To reach j from r every blocker must move, and the first of them only after its own
    prerequisites, which are moves of objects outside the blockers: d(j) >= min over r of
    (the blockers' weights + the least d(b), b in B_r(j)), 0 if some pose has no blocker. The
    objects counted are distinct and each is first moved from where it stands, so each weight is
    its own. Iterating from d = 0 keeps every iterate below the true values."""
    n = len(blockers)
    w = [1] * n if weights is None else list(weights)
    cap = sum(w)
    stuck = self_blocking(blockers)
    d: list = [None if stuck >> j & 1 else 0 for j in range(n)]
    for _ in range(n):
        new: list = []
        for j, row in enumerate(blockers):
            if d[j] is None:
                new.append(None)
                continue
            best = cap
            for b in row:
                if b is None or b & stuck:
                    continue  # this pose never reaches j: a stuck blocker never moves
                if b == 0:
                    best = 0
                    break
                members = [k for k in range(n) if b >> k & 1]
                best = min(best, sum(w[k] for k in members) + min(d[k] for k in members))
            new.append(best)
        if new == d:
            break
        d = new
    return tuple(d)
