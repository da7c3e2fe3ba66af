"""A grasp plan made without motion plans, after the motion-checked grasp search ran out, is checked
step by step and made again without the steps the arm cannot make."""

from __future__ import annotations

import dataclasses
import json

import pytest

from bridge.planner_service import view_from_request
from bridge.planning_call import plan_once
from motion.timing import MotionTimes
from tamp.actions import Move
from tamp.planner import plan_grasp
from tamp.problem import build_problem
from tests.conftest import ROOT, SAFETY_S

# Random draw 20's first grasp planning call with candidates 0.2 m beside the cell
# (`benchmarks/closed_loop.py --suite random --side-poses 0.2`), as the runtime made it: the target
# was seen from candidate 4, behind a box. The motion-checked grasp search runs out of its budget.
RECORDED = ROOT / "tests/data/random20-view1.json"
BUDGET = 200
"""Expansions of the call: the motion-checked search, then the plans without motion plans, half each."""


def _without_motion(plan, timer: MotionTimes) -> list:
    """The plan's arm steps the motion layer (IK, OMPL, coal) finds no motion for, in the world the
    plan predicts for each."""
    return [
        s.action
        for s in plan.grasp_steps
        if not isinstance(s.action, Move) and timer.evaluate(s.robot_pose, s.action, s.objects, s.hidden) is None
    ]


@pytest.mark.xfail(reason="its plans depend on OMPL wall-clock timeouts under CI load", strict=False)
def test_the_grasp_plan_after_the_motion_checked_search_ran_out_has_a_motion_for_every_arm_step():
    scene, poses, seen, grasping, banned, options, workspace = view_from_request(
        json.loads(RECORDED.read_text()), str(RECORDED)
    )
    options = options.replace(time_limit_s=SAFETY_S, max_expansions=BUDGET)
    assert grasping and not banned
    # The independent check gives OMPL ten times the robot file's time per query: seeded, it finds
    # what the planner's check found in time, whatever the machine's load.
    robot = dataclasses.replace(scene.robot, motion=scene.robot.motion.model_copy(update={"plan_timeout_s": 10.0}))
    motion = MotionTimes.from_spec(robot, poses.poses, workspace, options.seed)
    # What the same budget gives without the check: a plan whose grasp of the target the arm
    # cannot make from where its placements leave the objects.
    unchecked = plan_grasp(
        scene, dataclasses.replace(options.plan, max_expansions=BUDGET // 2), problem=build_problem(scene, poses, seen)
    )
    assert unchecked.grasp["success"] and _without_motion(unchecked, motion)
    _, plan = plan_once(scene, poses, seen, grasping, banned, options, workspace)
    assert plan.grasp_steps and not _without_motion(plan, motion)
    # Not compared byte for byte with a second call: the planner's motion queries are bounded by
    # OMPL's wall-clock timeout (`motion.plan_timeout_s`), and on a busy machine (CI's two test
    # workers) two calls ended with different last plans.
