"""Forward kinematics against a hand computation; closed-form IK against pinocchio FK."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motion.robot import RobotModel, horizontal_ik
from tamp.robot_file import load_robot
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def robot():
    spec = load_robot(ROOT / "configs/robots/ario.yaml")
    return RobotModel(spec.urdf_path, spec.arm.joints)


def test_forward_kinematics_by_hand(robot):
    # Shoulder at (0.15, 0, 1.05); links 0.35, 0.35, then 0.15 to the gripper centre.
    assert robot.forward(np.zeros(5))[:3, 3] == pytest.approx([1.0, 0.0, 1.05])
    # Yaw 90 deg, shoulder pitch +30 deg (down), elbow -30 deg (back to level), wrist 0:
    # upper arm reaches (0, 0.35 cos30, -0.35 sin30) from the shoulder, then 0.5 m level along +y.
    q = np.array([math.pi / 2, math.radians(30), math.radians(-30), 0.0, 0.0])
    expected = [0.15, 0.35 * math.cos(math.radians(30)) + 0.5, 1.05 - 0.35 * math.sin(math.radians(30))]
    T = robot.forward(q)
    assert T[:3, 3] == pytest.approx(expected, abs=1e-9)
    assert T[:3, 0] == pytest.approx([0.0, 1.0, 0.0], abs=1e-9)  # the gripper points along +y, level


def test_ik_reaches_sampled_targets_within_1_mm_and_1_degree(robot):
    rng = np.random.default_rng(0)
    reached = 0
    for _ in range(300):
        # Sample reachable targets by FK of random horizontal configurations, then solve back.
        a1, a2 = rng.uniform(-0.6, 1.2), rng.uniform(-2.4, 0.0)
        q = np.array([rng.uniform(-1.2, 1.2), -a1, -a2, a1 + a2, 0.0])
        if not robot.kinematics.within_limits(q):
            continue
        target = robot.forward(q)
        sol = horizontal_ik(robot.kinematics, target[:3, 3])
        assert sol is not None
        T = robot.forward(sol)
        assert np.linalg.norm(T[:3, 3] - target[:3, 3]) < 1e-3
        angle = math.degrees(math.acos(np.clip(T[:3, 0] @ target[:3, 0], -1, 1)))
        assert angle < 1.0
        assert abs(T[2, 0]) < math.sin(math.radians(1.0))  # horizontal
        reached += 1
    assert reached > 200


def test_ik_refuses_out_of_reach(robot):
    assert horizontal_ik(robot.kinematics, np.array([1.2, 0.0, 1.05])) is None
    assert horizontal_ik(robot.kinematics, np.array([0.16, 0.0, 1.05])) is None
