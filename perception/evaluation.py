"""Perceived scenes scored against the truth of a synthetic one (benchmarks, tests, `tamp perceive`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.objects import polygon_centroid
from tamp.geometry import Box, Cylinder, footprint_polygon
from tamp.world import Scene

KIND = {Cylinder: "cylinder", Box: "box"}


@dataclass(frozen=True)
class ObjectError:
    """One true object against the perceived object nearest to it."""

    true_id: str
    perceived_id: str | None
    classes: str
    """"cylinder" when both agree, "box/prism" when true and perceived differ."""
    class_right: bool
    position_m: float | None
    """Footprint centroid distance, m."""
    yaw_deg: float | None
    """For boxes: the long sides' directions compared (mod 180), deg."""
    height_m: float | None


def _kind(shape) -> str:
    return KIND.get(type(shape), "prism")


def _centroid(shape, pose) -> np.ndarray:
    return (
        polygon_centroid(footprint_polygon(shape, pose))
        if not isinstance(shape, Cylinder)
        else np.array([pose.x_m, pose.y_m])
    )


def match_objects(truth: Scene, perceived: Scene, max_distance_m: float = 0.05) -> list[ObjectError]:
    """Each true object (and the target where placed) against the perceived one nearest to its centroid."""
    pairs = [(o.id, o.shape, o.pose) for o in truth.objects]
    if truth.target.pose is not None:
        pairs.append(("target", truth.target.shape, truth.target.pose))
    found = [(o.id, o.shape, o.pose) for o in perceived.objects]
    if perceived.target.pose is not None:
        found.append(("target", perceived.target.shape, perceived.target.pose))
    rows = []
    for tid, tshape, tpose in pairs:
        tc = _centroid(tshape, tpose)
        best = min(found, key=lambda f: float(np.linalg.norm(_centroid(f[1], f[2]) - tc)), default=None)
        if best is None or np.linalg.norm(_centroid(best[1], best[2]) - tc) > max_distance_m:
            rows.append(ObjectError(tid, None, _kind(tshape) + "/-", False, None, None, None))
            continue
        pid, pshape, ppose = best
        kt, kp = _kind(tshape), _kind(pshape)
        yaw = None
        if isinstance(tshape, Box) and isinstance(pshape, Box):
            yaw = _box_long_axis_error(tshape, tpose.yaw_deg, pshape, ppose.yaw_deg)
        rows.append(
            ObjectError(
                tid,
                pid,
                kt if kt == kp else f"{kt}/{kp}",
                kt == kp,
                float(np.linalg.norm(_centroid(pshape, ppose) - tc)),
                yaw,
                abs(pshape.height_m - tshape.height_m),
            )
        )
    return rows


def _box_long_axis_error(a: Box, yaw_a: float, b: Box, yaw_b: float) -> float:
    la = yaw_a + (90.0 if a.size_m[1] > a.size_m[0] else 0.0)
    lb = yaw_b + (90.0 if b.size_m[1] > b.size_m[0] else 0.0)
    d = (la - lb) % 180.0
    return min(d, 180.0 - d)
