"""The target's pose from a view that shows part of it, against the true pose of rendered scenes.

A box target half hidden behind a bottle shows the camera one face's end: fitted as an unknown
object, its footprint is that sliver's, a centimetre or more from where the box stands, and the
grasp planner then finds no clear approach. Fitted with its known size, and kept out of the space
the view saw through, it lands within 5 mm.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from perception.render import TARGET_RGB, SensorNoise, T_world_optical, camera_for, render_items
from perception.workspace import WorkspacePrior
from perception.world_model import observe, target_model
from tamp.geometry import Box, Cylinder, Pose2
from tamp.problem import build_problem
from tamp.world import SceneObject, Target, load_scene
from tests.conftest import ROOT

TARGET = Box((0.045, 0.045, 0.12))
BOTTLE = Cylinder(0.035, 0.20)


def _observe(scene, robot_pose: int, seed: int):
    cam = scene.robot.head_camera
    T = T_world_optical(cam, build_problem(scene).robot_poses.poses[robot_pose])
    sensor = camera_for(
        cam,
        scene.workspace,
        render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose)),
    )
    frame = sensor.render(T, np.random.default_rng(seed), SensorNoise())
    points, rgb, _ = frame.world_points(T)
    model = target_model(scene.workspace, scene.target.shape, TARGET_RGB, sensor, T)
    return observe(
        points,
        rgb.astype(float),
        T[:3, 3],
        WorkspacePrior.around(scene.workspace, 0.08),
        scene.workspace.voxel_m,
        model,
        scene.target.shape,
        np.random.default_rng(seed),
        workspace=scene.workspace,
    )


def _scene(target: Pose2, *objects: SceneObject):
    a = load_scene(ROOT / "configs/scenes/a.yaml")
    return dataclasses.replace(a, objects=objects, target=Target(TARGET, target))


def _errors(scene, pose: Pose2) -> tuple[float, float]:
    """Distance from the true centre, m, and yaw error, deg (the box's 90 degree symmetry)."""
    true = scene.target.pose
    d = (pose.yaw_deg - true.yaw_deg) % 90.0
    return math.hypot(pose.x_m - true.x_m, pose.y_m - true.y_m), min(d, 90.0 - d)


@pytest.mark.parametrize(("yaw_deg", "lateral_m"), [(10.0, -0.03), (30.0, 0.03), (55.0, 0.02), (80.0, -0.03)])
def test_a_box_target_half_behind_a_bottle_is_placed_by_its_known_size(yaw_deg, lateral_m):
    seen_from = build_problem(_scene(Pose2(0.9, 0.0, 0.0))).robot_poses.start
    probe = _scene(Pose2(0.9, 0.0, 0.0))
    camera = build_problem(probe).visibility.camera_centre(seen_from)[:2]
    target_xy = np.array([0.92, 0.0])
    ahead = (target_xy - camera) / np.linalg.norm(target_xy - camera)
    side = np.array([-ahead[1], ahead[0]])
    # The bottle stands on the line of sight, 11 cm in front of the target, off to one side.
    bottle_xy = target_xy - 0.11 * ahead + lateral_m * side
    bottle = SceneObject("bottle", BOTTLE, Pose2(float(bottle_xy[0]), float(bottle_xy[1]), 0.0))
    scene = _scene(Pose2(0.92, 0.0, yaw_deg), bottle)
    observation = _observe(scene, seen_from, seed=0)
    assert observation.target_index is not None
    as_unknown = observation.objects[observation.target_index].pose
    assert _errors(scene, as_unknown)[0] > 0.008  # the sliver's own footprint is far off
    distance_m, yaw_error_deg = _errors(scene, observation.target_pose)
    assert distance_m < 0.005
    assert yaw_error_deg < 4.0


@pytest.mark.parametrize("yaw_deg", [0.0, 20.0, 45.0, 70.0])
def test_a_box_target_in_full_view_keeps_its_pose(yaw_deg):
    scene = _scene(Pose2(0.9, -0.05, yaw_deg))
    observation = _observe(scene, build_problem(scene).robot_poses.start, seed=1)
    distance_m, yaw_error_deg = _errors(scene, observation.target_pose)
    assert distance_m < 0.002
    assert yaw_error_deg < 3.0
