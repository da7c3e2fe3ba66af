"""Voxel visibility against exact ray casting (open3d RaycastingScene), and its properties."""

from __future__ import annotations

import numpy as np
import pytest

from perception.render import scene_caster
from tamp.geometry import Box, Cylinder, Pose2
from tamp.problem import visibility_model
from tamp.visibility import PinholeCamera, VisibilityModel
from tamp.world import Workspace, load_scene, robot_pose_candidates
from tests.conftest import SCENE_NAMES


def _raycast_visible(vis: VisibilityModel, robot_pose: int, objects) -> np.ndarray:
    """Reference: a ray from the camera to every voxel centre; seen if in view and nothing is hit first."""
    caster = scene_caster(vis.workspace, objects)
    centre = vis.camera_centre(robot_pose)
    pts = vis._points
    t_hit, _ = caster.first_hit(np.repeat(centre[None], len(pts), axis=0), pts - centre)
    in_view = vis.camera.in_view((pts - centre) @ vis.T_world_camera[robot_pose][:3, :3])
    return (in_view & (t_hit >= 1.0 - 1e-5)).reshape(vis.grid_shape)


@pytest.mark.slow
@pytest.mark.parametrize("name", SCENE_NAMES)
def test_visibility_agrees_with_ray_casting_on_every_scene_and_pose(scene_paths, name):
    scene = load_scene(scene_paths[name])
    poses = robot_pose_candidates(
        scene.workspace, scene.objects, scene.robot.planning.n_poses, scene.robot.planning.d_wr_m
    )
    vis = visibility_model(scene, poses, n_layers=scene.workspace.shape[2])  # the whole grid
    objects = [(o.shape, o.pose) for o in scene.objects]
    for r in range(len(poses.poses)):
        mine = vis.view(r, objects).visible
        ref = _raycast_visible(vis, r, objects)
        agreement = float((mine == ref).mean())
        assert agreement >= 0.995, f"pose {r}: {agreement:.4%}"
        assert ref.any() and (~ref).any()  # the case is not trivial


def _tiny_model(camera_xyz=(0.0, 0.0, 0.2)) -> VisibilityModel:
    ws = Workspace((0.5, -0.1, 0.0), (0.7, 0.1, 0.1), 0.01)
    cam = PinholeCamera(640, 480, 300.0, 300.0, 319.5, 239.5, 0.1, 5.0)
    T = np.eye(4)
    T[:3, 3] = camera_xyz
    return VisibilityModel(ws, cam, T, [Pose2(0.0, 0.0, 0.0)])


def test_hand_computed_shadow_of_a_box():
    # Camera at (0, 0, 0.2) on the floor's level 0; a 2 cm tall box spans x 0.55-0.57, y +-0.03.
    vis = _tiny_model()
    box = (Box((0.02, 0.06, 0.02)), Pose2(0.56, 0.0, 0.0))
    view = vis.view(0, [box])
    ws = vis.workspace
    ix = lambda x: int(round((x - ws.min_m[0]) / 0.01 - 0.5))  # noqa: E731
    iy = lambda y: int(round((y - ws.min_m[1]) / 0.01 - 0.5))  # noqa: E731
    # The ray to (0.605, 0, 0.005) passes x=0.57 at z = 0.2 - 0.195 * 0.57/0.605 = 0.0163 < 0.02: hidden.
    assert not view.visible[ix(0.605), iy(0.005), 0]
    # The ray to (0.695, 0, 0.005) passes x=0.57 at z = 0.2 - 0.195 * 0.57/0.695 = 0.040 > 0.02: seen.
    assert view.visible[ix(0.695), iy(0.005), 0]
    # Beside the box (y = 0.085) nothing blocks.
    assert view.visible[ix(0.605), iy(0.085), 0]
    # Inside the box: occupied, never visible.
    assert view.occupied[ix(0.565), iy(0.005), 0] and not view.visible[ix(0.565), iy(0.005), 0]


def test_camera_below_the_top_board_line_sees_nothing_behind_it():
    # A camera level with the cell's ceiling sees every voxel (the front is open); one high above
    # sees no voxel whose segment enters through the top face.
    vis_high = _tiny_model(camera_xyz=(0.0, 0.0, 2.0))
    vis_level = _tiny_model(camera_xyz=(0.0, 0.0, 0.05))
    assert vis_level.static_visible(0).all()
    # From z = 2.0 the segment to the deepest floor voxel (0.695, 0.005) crosses z = 0.1 at
    # x = 0.695 * 1.9 / 1.995 = 0.662 > 0.5: it entered through the top board.
    assert not vis_high.static_visible(0)[-1, 10, 0]


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_taking_an_object_away_never_hides_a_voxel(problems, name):
    problem = problems[name]
    objects = problem.objects()
    for r in range(len(problem.robot_poses.poses)):
        full = problem.visibility.view(r, objects)
        for i in range(len(objects)):
            fewer = problem.visibility.view(r, objects[:i] + objects[i + 1 :])
            assert not np.any(full.visible & ~fewer.visible)
            # What it occupied is now seen or unknown, never occupied.
            assert not np.any(fewer.occupied & ~full.occupied)


def test_moving_the_camera_changes_what_is_seen_but_cache_gives_same_answer(problems):
    problem = problems["g"]
    objects = problem.objects()
    first = problem.visibility.view(0, objects).visible.copy()
    again = problem.visibility.view(0, objects).visible
    assert np.array_equal(first, again)
    assert not np.array_equal(first, problem.visibility.view(1, objects).visible)


def test_every_shipped_object_is_seen_from_the_start(problems):
    for name, problem in problems.items():
        objects = problem.objects()
        for i in range(len(objects)):
            assert problem.visibility.object_seen(problem.robot_poses.start, objects, i), (name, i)


def test_object_hidden_behind_a_wall_of_boxes_is_not_seen():
    vis = _tiny_model(camera_xyz=(0.0, 0.0, 0.05))
    wall = (Box((0.02, 0.19, 0.1)), Pose2(0.52, 0.0, 0.0))
    small = (Cylinder(0.01, 0.03), Pose2(0.65, 0.0, 0.0))
    assert vis.object_seen(0, [wall, small], 0)
    assert not vis.object_seen(0, [wall, small], 1)
    assert vis.object_seen(0, [small], 0)
