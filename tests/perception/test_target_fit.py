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
from perception.target_fit import with_target_at, within_target
from perception.workspace import WorkspacePrior
from perception.world_model import observe, target_model
from tamp.geometry import Box, Cylinder, Pose2, Prism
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


# Random draw 0 (closed-loop suite): the target, a 3.44 cm bottle 9.6 cm tall, seen beside a bottle
# placed in front of it; its sliver did not register as the target and was fitted as this prism.
SLIVER = Prism(
    0.097,
    (
        (0.0136, 0.0094),
        (0.0132, 0.0126),
        (-0.0172, -0.0028),
        (-0.0133, -0.0072),
        (-0.007, -0.0088),
        (0.0015, -0.0073),
        (0.0099, -0.0026),
    ),
)
SLIVER_AT = Pose2(0.863373, 0.25622, 0.0)
BOTTLE_TARGET = Cylinder(0.0172, 0.096)
TARGET_AT = Pose2(0.859091, 0.265529, 0.0)


@pytest.mark.parametrize(
    "shape, pose, inside",
    [
        # the sliver's farthest corner is 18.0 mm from the target's axis: inside 17.2 + 10 mm
        (SLIVER, SLIVER_AT, True),
        # as tall as the target plus 2 cm: not part of it
        (dataclasses.replace(SLIVER, height_m=0.117), SLIVER_AT, False),
        # a 1 cm cube 15 mm off the axis: its corners at most 22.1 mm from it
        (Box((0.01, 0.01, 0.05)), Pose2(0.874091, 0.265529, 0.0), True),
        # a 2 cm cube 20 mm off: corners 34.1 mm away, past 27.2 mm
        (Box((0.02, 0.02, 0.05)), Pose2(0.879091, 0.265529, 0.0), False),
        # a bottle beside the target, 45 mm centre to centre
        (Cylinder(0.025, 0.09), Pose2(0.859091, 0.220529, 0.0), False),
    ],
)
def test_an_object_inside_the_target_s_footprint_and_height_is_part_of_it(shape, pose, inside):
    assert within_target(shape, pose, BOTTLE_TARGET, TARGET_AT) is inside


def test_the_scene_with_the_target_placed_keeps_every_object_but_its_part():
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    scene = dataclasses.replace(
        scene,
        objects=(*scene.objects, SceneObject("sliver", SLIVER, SLIVER_AT)),
        target=Target(BOTTLE_TARGET, None),
    )
    placed, parts = with_target_at(scene, TARGET_AT)
    assert parts == ("sliver",)
    assert [o.id for o in placed.objects] == [o.id for o in scene.objects[:-1]]
    assert placed.target.pose == TARGET_AT
