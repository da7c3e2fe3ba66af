"""OMPL arm and base planning: collision-free at a fine resolution, seeded, timed within limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motion.arm import JointLimits, path_time_s, plan_joint_path, segment_time_s, trapezoid_time_s
from motion.base import BaseLimits, lower_bound_s, path_duration_s, plan_base_path, turn_drive_turn_s
from motion.collision import CollisionWorld
from motion.robot import RobotModel, horizontal_ik
from tamp.geometry import Pose2
from tamp.visibility import T_world_base
from tamp.world import load_scene
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def arm():
    scene = load_scene(ROOT / "configs/scenes/h.yaml")
    robot = RobotModel(scene.robot.urdf_path, scene.robot.arm.joints)
    k = robot.kinematics
    limits = JointLimits(
        k.lower_rad,
        k.upper_rad,
        tuple(math.radians(v) for v in scene.robot.arm.max_joint_speed_deg_s),
        tuple(math.radians(v) for v in scene.robot.arm.max_joint_accel_deg_s2),
    )
    world = CollisionWorld(
        robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, [(o.shape, o.pose) for o in scene.objects]
    )
    return scene, robot, limits, world


def test_trapezoid_by_hand():
    assert trapezoid_time_s(1.0, 0.5, 1.0) == pytest.approx(2.0 + 0.5)  # cruise: d/v + v/a
    assert trapezoid_time_s(0.04, 0.5, 1.0) == pytest.approx(0.4)  # triangle: 2 sqrt(d/a)


def test_planned_paths_are_collision_free_at_fine_resolution(arm):
    scene, robot, limits, world = arm
    home = np.radians([0, -70, 140, -70, 0])
    goals = [
        horizontal_ik(robot.kinematics, np.array(p))
        for p in ([0.60, 0.20, 1.00], [0.58, -0.2, 1.10], [0.60, 0.0, 0.99])
    ]
    planned = 0
    for k, goal in enumerate(goals):
        assert goal is not None and not world.check(goal)
        path = plan_joint_path(world.check, home, goal, limits, seed=k)
        assert path is not None
        planned += 1
        assert np.allclose(path[0], home) and np.allclose(path[-1], goal)
        for a, b in zip(path, path[1:]):
            n = int(np.ceil(np.max(np.abs(b - a)) / math.radians(0.25))) + 1
            assert not any(world.check(a + (b - a) * t) for t in np.linspace(0, 1, n))
        assert path_time_s(path, limits) >= segment_time_s(home, goal, limits) - 1e-12
    assert planned == 3


PLAN_SCRIPT = """
import math, numpy as np
from motion.arm import JointLimits, plan_joint_path
from motion.collision import CollisionWorld
from motion.robot import RobotModel, horizontal_ik
from tamp.geometry import Pose2
from tamp.visibility import T_world_base
from tamp.world import load_scene
scene = load_scene("configs/scenes/h.yaml")
robot = RobotModel(scene.robot.urdf_path, scene.robot.arm.joints)
k = robot.kinematics
limits = JointLimits(k.lower_rad, k.upper_rad, (0.8,) * 5, (1.5,) * 5)
world = CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, [(o.shape, o.pose) for o in scene.objects])
a = horizontal_ik(k, np.array([0.55, 0.25, 1.12]))
b = horizontal_ik(k, np.array([0.56, -0.25, 1.00]))
for seed in (7, 8):
    path = plan_joint_path(world.check, a, b, limits, seed=seed, timeout_s=2.0)
    print(len(path), " ".join(f"{v:.9f}" for q in path for v in q))
"""


def test_planning_around_an_obstacle_is_seeded(arm):
    """OMPL's generator is process-global: the same queries in the same order give the same paths."""
    import subprocess
    import sys

    scene, robot, limits, world = arm
    a = horizontal_ik(robot.kinematics, np.array([0.55, 0.25, 1.12]))
    b = horizontal_ik(robot.kinematics, np.array([0.56, -0.25, 1.00]))
    assert not world.segment_free(a, b, 0.01)  # the straight move sweeps through bottles: OMPL is needed
    runs = [
        subprocess.run([sys.executable, "-c", PLAN_SCRIPT], cwd=ROOT, capture_output=True, text=True, timeout=120)
        for _ in range(2)
    ]
    assert all(r.returncode == 0 for r in runs), runs[0].stderr
    assert runs[0].stdout == runs[1].stdout
    assert len(runs[0].stdout.splitlines()) == 2 and "nanobind" not in runs[0].stderr + runs[1].stderr


def test_base_planner_and_durations(arm):
    scene = arm[0]
    limits = BaseLimits(0.25, 0.3, math.radians(40), math.radians(60), 0.28)
    a, b = Pose2(0.0, 0.1375, -10.0), Pose2(0.0, -0.1375, 10.0)
    path = plan_base_path(a, b, scene.workspace, limits, seed=0)
    assert path is not None and path[0] == a and path[-1] == b
    t = path_duration_s(path, limits)
    assert t >= lower_bound_s(a, b, limits)
    # Turn in place: only the yaw changes.
    assert turn_drive_turn_s(Pose2(0, 0, 0), Pose2(0, 0, 40), limits) == pytest.approx(
        trapezoid_time_s(math.radians(40), math.radians(40), math.radians(60))
    )
    # Into the shelf: refused.
    assert plan_base_path(a, Pose2(0.5, 0.0, 0.0), scene.workspace, limits, seed=0) is None
