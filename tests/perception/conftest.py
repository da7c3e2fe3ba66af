"""Rendered views of the shipped scenes, shared by the perception tests."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pytest

from tests.conftest import SCENES


@dataclass(frozen=True, eq=False)
class View:
    scene: object
    pose: int
    T_world_optical: np.ndarray
    points: np.ndarray
    rgb: np.ndarray
    labels: np.ndarray
    names: tuple


@lru_cache(maxsize=64)
def render_view(name: str, pose: int | None = None, seed: int = 0, noise: bool = True) -> View:
    from perception.render import SensorNoise, T_world_optical, camera_for, render_items
    from tamp.problem import build_problem
    from tamp.world import load_scene

    scene = load_scene(next(p for p in SCENES if p.stem == name))
    poses = build_problem(scene).robot_poses
    k = poses.start if pose is None else pose
    cam = scene.robot.head_camera
    items = render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose))
    T = T_world_optical(cam, poses.poses[k])
    frame = camera_for(cam, scene.workspace, items).render(
        T, np.random.default_rng(seed), SensorNoise() if noise else None
    )
    pts, rgb, labels = frame.world_points(T)
    return View(scene, k, T, pts, rgb.astype(float), labels, frame.names)


@pytest.fixture(scope="session")
def view():
    return render_view


@pytest.fixture(scope="session")
def robot_spec():
    from tamp.robot_file import load_robot
    from tests.conftest import ROOT

    return load_robot(ROOT / "configs" / "robots" / "ario.yaml")
