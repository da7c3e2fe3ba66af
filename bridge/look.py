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
