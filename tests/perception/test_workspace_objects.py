"""Workspace bounds, object classes and poses against the synthetic scenes' ground truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from perception.evaluation import match_objects
from perception.objects import CYLINDER_RADIUS_M, CYLINDER_RMS_M, fit_circle, perceive_objects, round_from
from perception.workspace import WorkspacePrior, detect_workspace
from perception.world_model import observe, scene_from_observation, snap_workspace, target_model
from tamp.errors import PerceptionError
from tests.conftest import SCENE_NAMES


def test_circle_fit_recovers_a_hand_made_arc():
    rng = np.random.default_rng(0)
    a = rng.uniform(-1.2, 1.2, 300)  # the front ~140 degrees only, as a camera sees a bottle
    xy = np.column_stack([0.8 - 0.033 * np.cos(a), 0.05 + 0.033 * np.sin(a)]) + rng.normal(0, 0.0005, (300, 2))
    centre, radius, rms, inliers = fit_circle(xy, np.random.default_rng(1))
    assert np.linalg.norm(centre - [0.8, 0.05]) < 0.001 and abs(radius - 0.033) < 0.001
    assert rms < 0.001 and inliers > 0.95


CAMERA_XY = np.array([0.0, 0.0])


def _arc(centre, radius_m, from_deg, to_deg, n=200, noise_m=0.0005, seed=0):
    rng = np.random.default_rng(seed)
    a = np.radians(rng.uniform(from_deg, to_deg, n))
    return np.column_stack([centre[0] + radius_m * np.cos(a), centre[1] + radius_m * np.sin(a)]) + rng.normal(
        0, noise_m, (n, 2)
    )


FLAT_FACE = np.column_stack([np.full(300, 0.86), np.linspace(0.026, 0.049, 300)]) + np.random.default_rng(0).normal(
    0, 0.0009, (300, 2)
)
"""2.3 cm of a box's face seen across, as in a recorded view of random draw 3."""


@pytest.mark.parametrize(
    "what, xy, circle, round_",
    [
        # a 3.3 cm bottle 80 cm ahead, its front 120 degrees (facing the camera at the origin)
        ("a bottle's near side", _arc((0.8, 0.0), 0.033, 120, 240), None, True),
        # the same arc with the camera behind the bottle's centre: the view would see its other side
        ("an arc bulging away from the camera", _arc((0.8, 0.0), 0.033, -60, 60), None, False),
        # the circle the view's fit put through the flat face: 6.5 cm, its centre 6.5 cm behind it
        ("a flat face", FLAT_FACE, (0.86 + 0.065, 0.0375), False),
        # two patches 70 degrees apart on one circle: a face and a fragment of something else
        ("two patches", np.vstack([_arc((0.9, 0.0), 0.08, 140, 160), _arc((0.9, 0.0), 0.08, 230, 250)]), None, False),
    ],
)
def test_only_points_of_a_round_object_make_a_cylinder(what, xy, circle, round_):
    if circle is None:
        centre, radius, rms, inliers = fit_circle(xy, np.random.default_rng(1))
        assert CYLINDER_RADIUS_M[0] <= radius <= CYLINDER_RADIUS_M[1] and rms < CYLINDER_RMS_M and inliers > 0.9
    else:
        centre = np.array(circle)
        d = np.linalg.norm(xy - centre, axis=1)
        rms = float(np.sqrt(np.mean((d - d.mean()) ** 2)))
        assert rms < CYLINDER_RMS_M
    assert round_from(xy, centre, CAMERA_XY, rms) is round_, what


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_workspace_bounds_within_a_centimetre(view, name):
    v = view(name)
    ws = detect_workspace(v.points, v.T_world_optical[:3, 3], WorkspacePrior.around(v.scene.workspace, 0.08))
    assert np.abs(np.subtract(ws.min_m, v.scene.workspace.min_m)).max() < 0.01
    assert np.abs(np.subtract(ws.max_m, v.scene.workspace.max_m)).max() < 0.01


def test_no_shelf_in_view_is_a_perception_error(view):
    v = view("a")
    with pytest.raises(PerceptionError, match="prior box"):
        detect_workspace(v.points, v.T_world_optical[:3, 3], WorkspacePrior((5.0, 5.0, 0.0), (6.0, 6.0, 1.0)))


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_objects_from_the_start_pose_have_the_right_class_and_position(view, name):
    v = view(name)
    ws = snap_workspace(
        detect_workspace(v.points, v.T_world_optical[:3, 3], WorkspacePrior.around(v.scene.workspace, 0.08))
    )
    objects = perceive_objects(v.points, v.rgb, ws, v.T_world_optical[:3, 3], np.random.default_rng(0))
    assert len(objects) == len(v.scene.objects)  # every object partly visible, the target hidden
    from perception.world_model import Observation

    scene = scene_from_observation(Observation(ws, tuple(objects), (), None, None), v.scene)
    rows = [r for r in match_objects(v.scene, scene) if r.true_id != "target"]
    assert all(r.class_right for r in rows), [(r.true_id, r.classes) for r in rows]
    for r in rows:
        limit = 0.003 if r.classes == "cylinder" else 0.03  # partly hidden prisms lose their back
        assert r.position_m < limit, (r.true_id, r.position_m)
        assert r.height_m < 0.003
        assert r.yaw_deg is None or r.yaw_deg < 5.0
    assert float(np.median([r.position_m for r in rows])) < 0.01


@pytest.mark.parametrize("name,pose", [("a", 0), ("a", 1), ("c", 2), ("h", 1), ("h", 2)])
def test_target_detected_exactly_when_it_is_in_view(view, name, pose):
    v = view(name, pose)
    model = target_model(v.scene.workspace, v.scene.target.shape, (220, 30, 40), _camera(v), _start_T(v))
    obs = observe(
        v.points,
        v.rgb,
        v.T_world_optical[:3, 3],
        WorkspacePrior.around(v.scene.workspace, 0.08),
        0.01,
        model,
        v.scene.target.shape,
        np.random.default_rng(0),
    )
    # Ground truth: the target counts as revealed when enough of it is in view to segment.
    target_pixels = int(np.sum(v.labels == v.names.index("target")))
    assert (obs.target_pose is not None) == (target_pixels > 300), target_pixels
    if obs.target_pose is not None:
        t = v.scene.target.pose
        assert math.hypot(obs.target_pose.x_m - t.x_m, obs.target_pose.y_m - t.y_m) < 0.01


def test_a_target_seen_in_part_behind_another_object_is_the_target_not_an_obstacle(robot_spec):
    # Random draw 22 (seed 0) from pose 2: about 580 pixels of the target beside a prism in front of
    # it. Taken for an ordinary object, it would occupy its own pose and no plan would look for it.
    from perception.render import SensorNoise, T_world_optical, camera_for, render_items
    from tamp.benchmark import redraw_until
    from tamp.problem import build_problem
    from tamp.random_cells import suite_scene

    scene = redraw_until(suite_scene(robot_spec, 22, 0), 22, 0, lambda s: True)
    cam = scene.robot.head_camera
    T = T_world_optical(cam, build_problem(scene).robot_poses.poses[2])
    items = render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose))
    frame = camera_for(cam, scene.workspace, items).render(T, np.random.default_rng(2), SensorNoise())
    points, rgb, labels = frame.world_points(T)
    target_pixels = int(np.sum(labels == frame.names.index("target")))
    assert 300 < target_pixels < 1000  # in part: a whole one shows 1,400-2,000
    model = target_model(scene.workspace, scene.target.shape, (220, 30, 40), camera_for(cam, scene.workspace, []), T)
    prior = WorkspacePrior.around(scene.workspace, 0.08)
    shape = scene.target.shape
    obs = observe(points, rgb.astype(float), T[:3, 3], prior, 0.01, model, shape, np.random.default_rng(0))
    t = scene.target.pose
    assert obs.target_pose is not None
    assert math.hypot(obs.target_pose.x_m - t.x_m, obs.target_pose.y_m - t.y_m) < 0.01


def _camera(v):
    from perception.render import camera_for

    return camera_for(v.scene.robot.head_camera, v.scene.workspace, [])


def _start_T(v):
    from perception.render import T_world_optical
    from tamp.problem import build_problem

    poses = build_problem(v.scene).robot_poses
    return T_world_optical(v.scene.robot.head_camera, poses.poses[poses.start])
