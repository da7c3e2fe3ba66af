"""An object's points across the views of a run.

One view sees an object from one side: a box seen at a corner gives its two near faces, a prism
its near edges, and the model fitted to them ends where the view did. The next view, from
another robot pose, sees other faces, and a model fitted to its points alone moves with the
viewpoint (3 cm on the random suite's cells: every move then looked like a changed world, and
the plans flipped between two poses). So each cluster a view segments is fitted again with the
points earlier views saw of the same object, those this view has not seen through: the model
grows towards the whole object and stays put while nothing moves it. An object the robot moved
keeps none of its old points (`ObjectPoints` are kept only while an object stands where they
were seen).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from perception.objects import PerceivedObject, fit_object
from tamp.footprint_distance import footprint_distance
from tamp.geometry import Pose2, Shape

SAME_OBJECT_M = 0.01
"""A cluster within this of an earlier view's object (their footprints' distance, m) continues it."""
STILL_THERE_M = 0.02
"""An object's points stay while the world model has it within this of where they were seen, m
(perception moves a model by millimetres; an action moves it by centimetres)."""
THIN_M = 0.004
"""The fused points keep one per cube of this side, m (the views' own sampling is about 3 mm)."""


@dataclass(frozen=True, eq=False)
class ObjectPoints:
    """The points the views so far saw of one object, and the model fitted to them."""

    points: np.ndarray
    """(n, 3) world frame, m."""
    rgb: np.ndarray
    """(n, 3) float 0-255."""
    shape: Shape
    pose: Pose2


@dataclass(frozen=True, eq=False)
class FusedView:
    """A view's objects fitted with what earlier views saw of them."""

    objects: tuple[PerceivedObject, ...]
    from_view: tuple[int, ...]
    """Which of the view's clusters each object is (the first, where several were fitted as one)."""
    target_index: int | None
    """Which of `objects` is the target, if the view saw it."""
    points: tuple[ObjectPoints, ...]
    """What to keep: the objects' points, then the earlier objects no cluster continued (they may stand hidden)."""


def fuse_views(
    objects: Sequence[PerceivedObject],
    skip: int | None,
    earlier: Sequence[ObjectPoints],
    still_there: Callable[[np.ndarray], np.ndarray],
    fit: Callable[[np.ndarray, np.ndarray, int], PerceivedObject],
) -> FusedView:
    """Every object of a view (but `skip`, the target) fitted again with the earlier points of
    the one earlier object it continues, where there is exactly one; `still_there(points)` is
    the mask of earlier points this view has not seen through; `fit(points, rgb, k)` fits a
    cluster.

    Clusters that continue the same one earlier object are its parts: an object placed in front
    of a box splits the box's image in two, and each part fitted alone with the box's old points
    would give the box twice (the next view's parts then continue two objects, none is fitted
    with the old points, and the box becomes two slivers the arm may be planned into). They are
    fitted as one, with the old points."""
    matches = {
        k: [
            i
            for i, e in enumerate(earlier)
            if footprint_distance(e.shape, e.pose, obj.shape, obj.pose) <= SAME_OBJECT_M
        ]
        for k, obj in enumerate(objects)
        if k != skip
    }
    parts: dict[int, list[int]] = {}
    for k, match in matches.items():
        if len(match) == 1:
            parts.setdefault(match[0], []).append(k)
    out, from_view, kept, target = [], [], [], None
    for k, obj in enumerate(objects):
        if k == skip:
            target = len(out)
            out.append(obj)
            from_view.append(k)
            continue
        if len(matches[k]) == 1:
            i = matches[k][0]
            group = parts[i]
            if k != group[0]:
                continue  # fitted with the first part
            old = earlier[i]
            stay = still_there(old.points)
            points, rgb = thin(
                np.vstack([objects[j].points for j in group] + [old.points[stay]]),
                np.vstack([objects[j].rgb for j in group] + [old.rgb[stay]]),
            )
            obj = fit(points, rgb, k)
        out.append(obj)
        from_view.append(k)
        kept.append(ObjectPoints(obj.points, obj.rgb, obj.shape, obj.pose))
    kept += [e for i, e in enumerate(earlier) if i not in parts]  # continued by none
    return FusedView(tuple(out), tuple(from_view), target, tuple(kept))


def standing(kept: Sequence[ObjectPoints], objects: Sequence[tuple[Shape, Pose2]]) -> tuple[ObjectPoints, ...]:
    """The kept points of objects the world model still has where they were seen (same kind of
    shape, centre within STILL_THERE_M): a moved object's old points would drag its model back."""
    return tuple(
        e
        for e in kept
        if any(
            type(s) is type(e.shape) and np.hypot(p.x_m - e.pose.x_m, p.y_m - e.pose.y_m) <= STILL_THERE_M
            for s, p in objects
        )
    )


def thin(points: np.ndarray, rgb: np.ndarray, cell_m: float = THIN_M) -> tuple[np.ndarray, np.ndarray]:
    """One point per cube of side `cell_m` (the first in order: the same input, the same points)."""
    keys = np.floor(points / cell_m).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    first.sort()
    return points[first], rgb[first]


def refit(floor_z_m: float, camera_centre: np.ndarray, seed: int, yaw_step_deg: float):
    """`fuse_views`'s `fit`: `perception.objects.fit_object` with a generator of its own per object."""

    def fit(points: np.ndarray, rgb: np.ndarray, k: int) -> PerceivedObject:
        return fit_object(points, rgb, floor_z_m, camera_centre, np.random.default_rng([seed, k]), yaw_step_deg)

    return fit
