"""One view as the runtime used it: the cloud, where the base stood, and what perception made of it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.world_model import Observation
from tamp.geometry import Pose2
from tamp.world import Scene


@dataclass(frozen=True, eq=False)
class Look:
    """One view as the runtime used it."""

    stamp_ns: int
    base: Pose2
    """Where the runtime believed the base stood when it placed the cloud."""
    obs: Observation
    scene: Scene
    points_world: np.ndarray
    rgb: np.ndarray
    points_optical: np.ndarray
    """The organised cloud as it came, (h, w, 3): its depth confirms what the view saw empty."""
    T_world_camera: np.ndarray
    rgb_image: np.ndarray

    @property
    def objects(self) -> tuple:
        return tuple((o.shape, o.pose) for o in self.scene.objects)


def next_view(poses: tuple[Pose2, ...], current: int, looked_from: frozenset[int]) -> int | None:
    """The candidate to look from next when the search has nothing left but the target is not in
    view: the nearest one no view has been taken from since the search began again (ties to the
    lower index), or None when every one has."""
    here = poses[current]
    unlooked = [k for k in range(len(poses)) if k not in looked_from and k != current]
    if not unlooked:
        return None
    return min(unlooked, key=lambda k: (np.hypot(poses[k].x_m - here.x_m, poses[k].y_m - here.y_m), k))
