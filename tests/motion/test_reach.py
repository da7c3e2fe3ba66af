"""The coal-backed ReachChecker: the access classes on hand cases, and a plan made with it."""

from __future__ import annotations

import numpy as np
import pytest

from motion.reach import CoalReach
from tamp.actions import BLOCKED, MANIPULABLE, OUT_OF_REACH
from tamp.geometry import Cylinder, Pose2
from tamp.planner import PlanOptions, plan_scene
from tamp.problem import build_problem
from tamp.world import load_scene

from tests.conftest import ROOT


@pytest.fixture(scope="module")
def scene_and_reach():
    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    problem = build_problem(scene)
    return scene, problem, CoalReach.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)


def test_coal_access_classes(scene_and_reach):
    scene, _, reach = scene_and_reach
    none = np.zeros(scene.workspace.shape[:2], dtype=bool)
    bottle = Cylinder(0.033, 0.22)
    front, behind, aside = Pose2(0.70, 0.0, 0.0), Pose2(0.86, 0.0, 0.0), Pose2(0.86, 0.17, 0.0)
    assert reach.access(1, bottle, behind, [(bottle, front)], none) == BLOCKED  # the forearm would pass through it
    assert reach.access(1, bottle, aside, [(bottle, front)], none) == MANIPULABLE
    assert reach.access(1, bottle, front, [], none) == MANIPULABLE
    assert reach.blocks(1, bottle, behind, bottle, front) and not reach.blocks(1, bottle, aside, bottle, front)
    hidden = none.copy()
    hidden[5, 27] = True  # a possible target pose's cell at (0.69, 0.0), in the approach
    assert reach.access(1, bottle, behind, [], hidden) == BLOCKED
    # Beyond the arm: no IK solution.
    ws = scene.workspace
    far_ws = type(ws)((0.635, -0.275, 0.93), (1.4, 0.275, 1.27), 0.01)
    far = CoalReach(reach.robot, reach.robot_poses, far_ws, reach.corridor, 0.5, 0.12, 0.05)
    assert far.access(1, bottle, Pose2(1.3, 0.0, 0.0), [], np.zeros(far_ws.shape[:2], dtype=bool)) == OUT_OF_REACH


def test_plan_with_coal_reach_is_valid(scene_and_reach):
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    problem = build_problem(scene)
    reach = CoalReach.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
    plan = plan_scene(scene, PlanOptions(times="fixed", time_limit_s=120), reach=reach, problem=problem)
    assert plan.success
    d = plan.to_dict()
    assert sum(a["revealed"] for a in d["search"]["actions"]) == pytest.approx(1.0)
