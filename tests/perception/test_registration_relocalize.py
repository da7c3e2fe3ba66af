"""Registration across views and kiss-icp relocalisation against the synthetic ground truth."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import yaml
from scipy.spatial import cKDTree

from perception.objects import segment
from perception.registration import DatabaseObject, describe, register
from perception.relocalize import Relocalizer
from perception.render import T_BODY_OPTICAL
from tamp.geometry import Pose2
from tamp.visibility import transform_from_xyz_rpy
from tests.conftest import BUDGET, ROOT, SAFETY_S, first_fast

G_BUDGET = 800
"""Expansions the perceived g may take before its most revealing path is judged (the true g plans in 653)."""


def _objects_of(v):
    """Segmented objects of a view with the id of the object each one truly is."""
    out = []
    tree = cKDTree(v.points)
    for pts, col in segment(v.points, v.rgb, v.scene.workspace):
        _, idx = tree.query(pts)
        labels, counts = np.unique(v.labels[idx], return_counts=True)
        out.append((v.names[labels[np.argmax(counts)]], describe(pts, col, v.T_world_optical[:3, 3])))
    return out


@pytest.mark.parametrize("name", first_fast(["a", "b", "f", "g", "i"]))
def test_registration_maps_every_object_right_between_every_pair_of_views(view, name):
    views = [_objects_of(view(name, k)) for k in range(3)]
    for a in range(3):
        for b in range(3):
            if a == b:
                continue
            database = [DatabaseObject(oid, (cloud,)) for oid, cloud in views[a]]
            mapping = register([c for _, c in views[b]], database)
            for (oid, _), m in zip(views[b], mapping):
                expected = oid if oid in [d.id for d in database] else None
                assert (database[m].id if m is not None else None) == expected, (name, a, b, oid)


def test_registration_follows_a_moved_object_by_its_look(view):
    # Database from pose 0; the observation's objects are described after a 6 cm shift of one
    # object's points: colour and shape still win over the position cue.
    views = _objects_of(view("g", 0))
    database = [DatabaseObject(oid, (c,)) for oid, c in views]
    moved = [type(c)(c.keypoints + ([0.0, 0.06, 0.0] if oid == "bottle_1" else 0.0), c.descriptors) for oid, c in views]
    mapping = register(moved, database)
    assert [database[m].id for m in mapping] == [oid for oid, _ in views]


@pytest.mark.slow
@pytest.mark.parametrize("trial", range(4))
def test_relocalisation_recovers_odometry_errors_of_10_cm_and_10_degrees(view, trial):
    rng = np.random.default_rng(trial)
    start = view("g")
    k = [0, 2, 0, 2][trial]
    current = view("g", k, seed=10 + trial)
    T_base_optical = (
        transform_from_xyz_rpy(current.scene.robot.head_camera.xyz_m, current.scene.robot.head_camera.rpy_deg)
        @ T_BODY_OPTICAL
    )
    T_world_base = current.T_world_optical @ np.linalg.inv(T_base_optical)
    scan = (current.points - T_world_base[:3, 3]) @ T_world_base[:3, :3]
    truth = Pose2(
        float(T_world_base[0, 3]),
        float(T_world_base[1, 3]),
        math.degrees(math.atan2(T_world_base[1, 0], T_world_base[0, 0])),
    )
    a = rng.uniform(0, 2 * math.pi)
    guess = Pose2(
        truth.x_m + 0.1 * math.cos(a), truth.y_m + 0.1 * math.sin(a), truth.yaw_deg + (10.0 if trial % 2 else -10.0)
    )
    result = Relocalizer().relocalize(start.points, scan, guess)
    assert math.hypot(result.pose.x_m - truth.x_m, result.pose.y_m - truth.y_m) < 0.01
    assert abs((result.pose.yaw_deg - truth.yaw_deg + 180) % 360 - 180) < 0.5


@pytest.mark.parametrize("seed", first_fast([2, 3, 5]))
def test_relocalisation_from_a_guess_1_cm_off_does_not_slide_along_the_shelf(seed):
    """h trial 3: after a base correction the scan from candidate 0 was registered
    against the start view; the coarse point-to-point fits slid 12-17 cm along the boards from a
    guess 1 cm / 0.9 deg off (6 of 10 sensor seeds), and the base error left made the palm touch
    a board. Truth, guess and placement are that run's."""
    from motion.feasible_times import graspable_when_cleared
    from perception.render import SensorNoise, T_world_optical, camera_for, render_items
    from tamp.benchmark import redraw_until
    from tamp.visibility import T_world_base
    from tamp.world import load_scene

    scene = redraw_until(load_scene(ROOT / "configs/scenes/h.yaml"), 3, 0, graspable_when_cleared)
    items = render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose))

    def cloud(base: Pose2, rng_seed: int) -> np.ndarray:
        T = T_world_optical(scene.robot.head_camera, base)
        return (
            camera_for(scene.robot.head_camera, scene.workspace, items)
            .render(T, np.random.default_rng(rng_seed), SensorNoise())
            .world_points(T)[0]
        )

    truth, guess = Pose2(-0.001208, 0.143711, 349.675108), Pose2(0.000242, 0.134326, 348.791167)
    T_base_world = np.linalg.inv(T_world_base(truth))
    scan = cloud(truth, seed + 1) @ T_base_world[:3, :3].T + T_base_world[:3, 3]
    result = Relocalizer().relocalize(cloud(Pose2(0.0, 0.0, 0.0), 0), scan, guess)
    assert math.hypot(result.pose.x_m - truth.x_m, result.pose.y_m - truth.y_m) < 0.003
    assert abs((result.pose.yaw_deg - truth.yaw_deg + 180) % 360 - 180) < 0.2


def test_perceive_prints_a_scene_that_plans():
    perceived = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "perceive", str(ROOT / "configs/scenes/a.yaml")],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    )
    data = yaml.safe_load(perceived.stdout)
    assert data["format"] == "tamp-scene/1" and len(data["objects"]) == 3 and "pose" not in data["target"]
    assert "position mm" in perceived.stderr
    planned = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "plan",
            "-",
            "--times",
            "fixed",
            "--json",
            "-",
            "--no-timing",
            "--max-expansions",
            str(BUDGET),
        ],
        input=perceived.stdout,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert planned.returncode == 0, planned.stderr
    assert '"success": true' in planned.stdout


def test_perceive_names_a_missing_cloud_file(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "perceive",
            str(ROOT / "configs/scenes/a.yaml"),
            "--cloud",
            str(tmp_path / "x.ply"),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert r.returncode == 2 and "x.ply" in r.stderr and "does not exist" in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name", ["a", "b", "c", "d", "e", "f", "g", "h", "i"])
def test_planner_succeeds_on_the_perceived_scene(view, name):
    from perception.render import TARGET_RGB, camera_for
    from perception.workspace import WorkspacePrior
    from perception.world_model import observe, scene_from_observation, target_model
    from tamp.planner import PlanOptions, plan_scene

    v = view(name)
    model = target_model(
        v.scene.workspace,
        v.scene.target.shape,
        TARGET_RGB,
        camera_for(v.scene.robot.head_camera, v.scene.workspace, []),
        v.T_world_optical,
    )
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
    scene = scene_from_observation(obs, v.scene)
    assert obs.target_pose is None and len(scene.objects) == len(v.scene.objects)
    if name == "g":
        # g's true scene plans (the box pushed as far as the shelf allows, 13 deg); perceived, the
        # sampled placements of the bottles may all stand in that push's way (no complete plan
        # within a small budget), and the most revealing path then reveals nearly all.
        options = PlanOptions("proposed", "fixed", SAFETY_S, 20, 0, max_expansions=G_BUDGET)
        result, truth = plan_scene(scene, options), plan_scene(v.scene, options)
        assert truth.success, truth.reason
        assert result.success or result.partial_revealed >= 0.9
        return
    options = PlanOptions("proposed", "fixed", SAFETY_S, 20, 0, max_expansions=BUDGET)
    result = plan_scene(scene, options)
    if name == "i":
        # i's tray as shipped is wider than the open fingers across every approach, with no room
        # to push it (tests/tamp/test_stuck.py): perceived as in truth, what it alone hides is
        # never revealed, and the plan reveals the rest.
        truth = plan_scene(v.scene, options)
        assert "tray can be neither grasped nor pushed" in truth.reason
        assert not result.success and "can never be revealed" in result.reason
        assert result.partial_revealed == pytest.approx(truth.partial_revealed, abs=0.05)
        return
    assert result.success, result.reason


def test_a_view_covers_what_lies_in_its_image_and_not_behind_what_it_saw():
    from perception.relocalize import ViewCoverage

    # A 4 x 4 px pinhole looking down +z at a wall 1 m away (optical frame = world frame); one pixel without a return.
    depth = np.ones((4, 4))
    depth[0, 0] = np.nan
    coverage = ViewCoverage(depth, np.eye(4), fx_px=4.0, fy_px=4.0, cx_px=1.5, cy_px=1.5)
    points = np.array(
        [
            [0.0, 0.0, 0.5],  # in front of the wall: seen
            [0.0, 0.0, 1.02],  # on the wall, within the 3 cm behind it noise may put it
            [0.0, 0.0, 1.10],  # 10 cm behind the wall: hidden from the view
            [2.0, 0.0, 1.00],  # outside the image (u = 9.5)
            [0.0, 0.0, -1.0],  # behind the camera
            [-0.375, -0.375, 1.0],  # on the pixel (0, 0) with no return
        ]
    )
    assert coverage.covers(points).tolist() == [True, True, False, False, False, False]


@pytest.mark.parametrize("candidate", [3, 4])
def test_a_view_from_beside_the_cell_relocalises_on_what_the_start_view_saw_of_it(candidate):
    """From the candidates 0.2 m beyond g's side boards the head sees the room and the shelf's outer
    side the start view never did: 26-29% of the scan lies on the start view's map, below the 30% a
    view from in front keeps, so judged by all of it the relocalisation fails and odometry's 2 cm /
    2 degrees stay; judged and registered by what the start view could see of it (`ViewCoverage`)
    it is placed within 4 mm and 0.3 degrees."""
    from bridge.localise import Localiser
    from perception.relocalize import ViewCoverage
    from perception.render import SensorNoise, T_world_optical, camera_for, render_items
    from tamp.problem import build_problem
    from tamp.visibility import T_world_base
    from tamp.world import load_scene

    scene = load_scene(ROOT / "configs/scenes/g.yaml").with_side_poses(0.2)
    camera = scene.robot.head_camera
    items = render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose))
    poses = build_problem(scene).robot_poses

    def render(base: Pose2, seed: int):
        T = T_world_optical(camera, base)
        return T, camera_for(camera, scene.workspace, items).render(T, np.random.default_rng(seed), SensorNoise())

    T_start, start = render(poses.poses[poses.start], 0)
    truth = poses.poses[candidate]
    T, view = render(truth, 10 + candidate)
    placed_at = Pose2(truth.x_m + 0.014, truth.y_m - 0.014, truth.yaw_deg + 2.0)  # odometry's guess
    T_placed_true = T_world_base(placed_at) @ np.linalg.inv(T_world_base(truth))
    points = view.world_points(T)[0] @ T_placed_true[:3, :3].T + T_placed_true[:3, 3]  # as the runtime places them

    start_points = start.world_points(T_start)[0]
    assert Localiser(scene.workspace, start_points, 0.05, 5.0).locate(start_points, points, placed_at).pose is None
    coverage = ViewCoverage.of_view(start.points, T_start, camera)
    fix = Localiser(scene.workspace, start_points, 0.05, 5.0, coverage=coverage).locate(start_points, points, placed_at)
    assert fix.pose is not None
    # registered on all of the scan, the start view's objects seen from another side pull it 5-7 mm off
    assert math.hypot(fix.pose.x_m - truth.x_m, fix.pose.y_m - truth.y_m) < 0.004
    assert abs((fix.pose.yaw_deg - truth.yaw_deg + 180) % 360 - 180) < 0.3
