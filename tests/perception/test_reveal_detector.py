"""The planner's reveal rule against what perception's detector recognises in a rendered view.

A target standing almost straight behind a bottle shows the camera a sliver: the renderer (exact
ray casting) gives it some hundred pixels, perception does not recognise it, and the planner must
not count its pose revealed, or it would plan to look there and stop searching. The thesis's rule
(one seen voxel) does count it; the default rule (`reveal_min_area_m2`) does not, and still counts
a target showing a third of its width.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception.render import TARGET_RGB, SensorNoise, T_world_optical, camera_for, render_items
from perception.workspace import WorkspacePrior
from perception.world_model import observe, target_model
from tamp.geometry import Pose2
from tamp.hidden import footprint_offsets, possible_target_poses
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import ROOT


def _behind_the_bottle(scene, robot_pose: int, lateral_m: float) -> Pose2:
    """A target pose 9 cm behind the bottle along the camera's line of sight, moved sideways, on a cell centre."""
    problem = build_problem(scene)
    centre = problem.visibility.camera_centre(robot_pose)[:2]
    bottle = np.array([scene.objects[0].pose.x_m, scene.objects[0].pose.y_m])
    ahead = (bottle - centre) / np.linalg.norm(bottle - centre)
    side = np.array([-ahead[1], ahead[0]])
    x, y = bottle + 0.09 * ahead + lateral_m * side
    ws = scene.workspace
    xs, ys = ws.centres(0), ws.centres(1)
    return Pose2(float(xs[np.argmin(abs(xs - x))]), float(ys[np.argmin(abs(ys - y))]), 0.0)


def _case(lateral_m: float):
    """Scene h's cell with its middle bottle alone in front of the target."""
    truth = load_scene(ROOT / "configs" / "scenes" / "h.yaml")
    scene = dataclasses.replace(truth, objects=(truth.objects[1],))
    robot_pose = build_problem(scene).robot_poses.start
    target = dataclasses.replace(scene.target, pose=_behind_the_bottle(scene, robot_pose, lateral_m))
    return dataclasses.replace(scene, target=target), robot_pose


def _target_unknown(scene):
    """The planning problem of the scene as the robot has it: the target's pose unknown."""
    return build_problem(dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=None)))


def _model_reveals(scene, robot_pose: int) -> bool:
    """Whether the planner's rule counts the target's true pose revealed from `robot_pose`."""
    problem = _target_unknown(scene)
    ws = scene.workspace
    every_pose = possible_target_poses(
        ws,
        scene.target.shape,
        np.ones(problem.visibility.grid_shape, dtype=bool),
        5.0,
        problem.objects(),
        reveal_min_area_m2=scene.robot.planning.reveal_min_area_m2,
    )
    ix = int(np.argmin(abs(ws.centres(0) - scene.target.pose.x_m)))
    iy = int(np.argmin(abs(ws.centres(1) - scene.target.pose.y_m)))
    (i,) = np.flatnonzero((every_pose.ix == ix) & (every_pose.iy == iy))
    return bool(every_pose.revealed(problem.visibility.view(robot_pose, problem.objects()).visible)[i])


def _rendered(scene, robot_pose: int, seed: int):
    """Target pixels in the rendered view, and whether perception recognised the target in it."""
    cam = scene.robot.head_camera
    poses = build_problem(scene).robot_poses
    T = T_world_optical(cam, poses.poses[robot_pose])
    sensor = camera_for(
        cam,
        scene.workspace,
        render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose)),
    )
    frame = sensor.render(T, np.random.default_rng(seed), SensorNoise())
    points, rgb, labels = frame.world_points(T)
    pixels = int((labels == sensor.names.index("target")).sum())
    model = target_model(scene.workspace, scene.target.shape, TARGET_RGB, sensor, T)
    observation = observe(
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
    return pixels, observation.target_index is not None


def _seen_cells(scene, robot_pose: int) -> int:
    """Footprint cells of the target's true pose with a seen voxel above half its height (the truth's view)."""
    problem = _target_unknown(scene)
    visible = problem.visibility.view(robot_pose, problem.objects()).visible[:, :, problem.hidden.band]
    ws = scene.workspace
    ix = int(np.argmin(abs(ws.centres(0) - scene.target.pose.x_m)))
    iy = int(np.argmin(abs(ws.centres(1) - scene.target.pose.y_m)))
    offsets = footprint_offsets(scene.target.shape, 0.0, ws.voxel_m)
    return int(visible[ix + offsets[:, 0], iy + offsets[:, 1]].any(axis=1).sum())


@pytest.mark.parametrize("seed", [0, 1])
def test_a_target_seen_by_a_sliver_is_not_revealed(seed):
    scene, robot_pose = _case(0.01)
    pixels, detected = _rendered(scene, robot_pose, seed)
    assert 100 < pixels < 600  # in view, by a sliver: the renderer's exact count
    assert not detected
    assert 0 < _seen_cells(scene, robot_pose) < 6
    assert not _model_reveals(scene, robot_pose)
    assert _model_reveals(scene.with_reveal_min_area(0.0), robot_pose)  # the thesis's perfect detector


@pytest.mark.parametrize("seed", [0, 1])
def test_a_target_showing_a_third_of_its_width_is_revealed_and_detected(seed):
    scene, robot_pose = _case(0.03)
    pixels, detected = _rendered(scene, robot_pose, seed)
    assert pixels > 1000
    assert detected
    assert _model_reveals(scene, robot_pose)
