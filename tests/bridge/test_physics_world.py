"""MuJoCo as the judge: grasps hold by contact, a grasp too wide for the fingers fails, a push
moves a box by what the hand travels. Cases with answers worked out from the geometry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

pytest.importorskip("mujoco")

from bridge.physics_world import PhysicsWorld  # noqa: E402
from bridge.sim_world import NO_NOISE  # noqa: E402
from motion.robot import RobotModel, horizontal_ik  # noqa: E402
from tamp.geometry import Box, Cylinder, Pose2  # noqa: E402
from tamp.world import load_scene  # noqa: E402
from tests.conftest import ROOT  # noqa: E402

SHOULDER_X_M = 0.15
"""The shoulder-yaw axis in the base frame (robot file): the base stands at the origin."""


def _world(objects: list[tuple[str, object, Pose2]], target: Pose2 = Pose2(0.95, -0.25, 0.0)) -> PhysicsWorld:
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    template = scene.objects[0]
    objs = tuple(dataclasses.replace(template, id=oid, shape=shape, pose=pose) for oid, shape, pose in objects)
    scene = dataclasses.replace(scene, objects=objs, target=dataclasses.replace(scene.target, pose=target))
    return PhysicsWorld(
        scene, RobotModel(scene.robot.urdf_path, scene.robot.arm.joints), np.random.default_rng(0), NO_NOISE
    )


def _ik(world: PhysicsWorld, x: float, y: float, z: float) -> list[float]:
    q = horizontal_ik(world.robot.kinematics, np.array([x, y, z]))
    assert q is not None, (x, y, z)
    return q.tolist()


def _along(x_m: float, y_m: float, back_m: float) -> tuple[float, float]:
    """The point `back_m` short of (x, y) on the line from the shoulder axis."""
    d = math.hypot(x_m - SHOULDER_X_M, y_m)
    return SHOULDER_X_M + (x_m - SHOULDER_X_M) * (d - back_m) / d, y_m * (d - back_m) / d


def test_a_grasped_bottle_is_lifted_and_stays_in_the_hand_through_a_base_move():
    bottle = (0.73, -0.02)
    w = _world([("bottle", Cylinder(0.033, 0.22), Pose2(*bottle, 0.0))])
    floor = w.scene.workspace.min_m[2]
    z = floor + 0.11  # half the bottle's height
    pre, grasp = _ik(w, *_along(*bottle, 0.15), z), _ik(w, *bottle, z)
    w.execute([(w.q.tolist(), 0.0), (pre, 3.0), (grasp, 5.0)])
    assert w.held is None
    w.gripper(0.0)
    assert w.held == "bottle"
    assert 0.055 < w.width_m < 0.066  # the fingers stop at the bottle's 6.6 cm, pressing into it by millimetres
    lift = _ik(w, *bottle, z + 0.03)
    out = _ik(w, *_along(*bottle, 0.2), z + 0.03)
    w.execute([(grasp, 0.0), (lift, 1.0), (out, 3.0)])
    assert w.held == "bottle" and w.height_m("bottle") > 0.015  # 3 cm commanded; the arm gives under 0.5 kg
    x_before = w.objects["bottle"][1].x_m
    w.goto([(-0.3, 0.0, 0.0)])
    assert w.held == "bottle" and w.height_m("bottle") > 0.015
    assert w.objects["bottle"][1].x_m == pytest.approx(x_before - 0.3, abs=0.005)  # carried with the base
    assert w.toppled == [] and w.collisions == []


def test_a_grasp_across_a_face_wider_than_the_open_fingers_fails():
    # g's box: 22 cm across the approach against the 11 cm the fingers open.
    box = (0.80, 0.0)
    w = _world([("box", Box((0.08, 0.22, 0.25)), Pose2(*box, 0.0))])
    z = w.scene.workspace.min_m[2] + 0.11
    pre, grasp = _ik(w, *_along(*box, 0.15), z), _ik(w, *box, z)
    w.execute([(w.q.tolist(), 0.0), (pre, 3.0), (grasp, 5.0)])
    # The fingertips meet the box's face, not its sides: they push it back as the hand goes in,
    # and closing squeezes nothing.
    assert w.objects["box"][1].x_m > box[0] + 0.05
    w.gripper(0.0)
    assert w.held is None
    assert all(f < 1.0 for f in w.finger_forces_n().get("box", (0.0, 0.0)))


def test_a_push_moves_a_box_by_what_the_hand_travels_past_its_face_without_lifting_it():
    box = Box((0.08, 0.10, 0.15))
    w = _world([("box", box, Pose2(0.75, 0.0, 0.0))])
    z = w.scene.workspace.min_m[2] + 0.05
    w.gripper(0.0)  # a closed hand pushes
    tip = w.scene.robot.gripper.fingertip_reach_m  # the fingertips reach this far past the grasp point
    face = 0.75 - box.size_m[0] / 2
    start, end = face - tip - 0.02, face - tip + 0.05  # 5 cm past the face
    w.execute([(w.q.tolist(), 0.0), (_ik(w, start, 0.0, z), 3.0), (_ik(w, end, 0.0, z), 6.0)])
    moved = w.objects["box"][1].x_m - 0.75
    assert moved == pytest.approx(0.05, abs=0.01)
    assert abs(w.objects["box"][1].y_m) < 0.01 and abs((w.objects["box"][1].yaw_deg + 180) % 360 - 180) < 5.0
    assert abs(w.height_m("box")) < 0.002 and w.toppled == []


@pytest.mark.slow
def test_tamp_simulate_with_mujoco_physics_ends_with_the_target_held():
    import subprocess
    import sys

    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "simulate",
            "configs/scenes/a.yaml",
            "--physics",
            "mujoco",
            "--no-record",
            "--max-expansions",
            "5000",
            "--time-limit",
            "3600",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=900,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "target grasped and held" in res.stdout


def test_the_hand_follows_its_commanded_path_at_the_arms_speed():
    # A reach across the cell at the arm's joint speed limits (the motion layer's timing): a
    # position servo without velocity feed-forward would trail it by (kv + friction) / kp times
    # the joint speed, 0.055 s x 0.6 rad/s x 0.6 m = 2 cm at the hand.
    from motion.arm import segment_time_s
    from motion.timing import MotionTimes

    w = _world([])
    z = w.scene.workspace.min_m[2] + 0.1
    a, b = np.array(_ik(w, 0.70, 0.20, z)), np.array(_ik(w, 0.70, -0.20, z))
    limits = MotionTimes.from_spec(w.scene.robot, [Pose2(0.0, 0.0, 0.0)], w.scene.workspace).arm_limits
    w.execute([(w.q.tolist(), 0.0), (a.tolist(), 3.0)])
    duration_s = segment_time_s(a, b, limits)
    assert np.max(np.abs(b - a)) / duration_s > 0.3  # rad/s: a fast move, not a crawl
    w.execute([(a.tolist(), 0.0), (b.tolist(), duration_s)])
    assert w.tracking_m < 0.004
