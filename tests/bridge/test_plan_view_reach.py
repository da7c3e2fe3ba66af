"""A planning call the corridor model leaves with nothing to do is made again with coal's reach."""

from __future__ import annotations

import json

import pytest

from bridge.planner_service import view_from_request
from bridge.planning_call import actionable, plan_once, plan_view
from motion.timing import MotionTimes
from tamp.actions import GraspPlace, Move
from tests.conftest import ROOT, SAFETY_S

# f trial 3's last planning call, as the runtime made it: three objects moved,
# the grasp of a bottle banned. All that is left to reveal is behind the snack, whose corridor
# from candidate 0 the bottle beside it cuts; the arm's real approach passes the bottle.
RECORDED = ROOT / "tests/data/f3-view7.json"
CORRIDOR_BUDGET = 400
"""Expansions each search of the call may take: the corridor's finds nothing to act on in them."""


@pytest.mark.slow
def test_the_corridor_s_dead_end_is_planned_again_with_coal_and_the_arm_can_make_the_plan():
    scene, poses, seen, grasping, banned, options, workspace = view_from_request(
        json.loads(RECORDED.read_text()), str(RECORDED)
    )
    options = options.replace(time_limit_s=SAFETY_S, max_expansions=CORRIDOR_BUDGET)
    assert options.reach == "corridor" and not grasping
    _, stuck = plan_once(scene, poses, seen, grasping, banned, options, workspace, None)
    assert not actionable(stuck, grasping) and not stuck.steps
    _, plan = plan_view(scene, poses, seen, grasping, banned, options, workspace)
    assert plan.success and plan.stats["reach"] == "coal"
    # Independent of either reach model: the motion layer (IK, OMPL, coal) plans every arm step
    # of the plan up to its next move, in the world the plan predicts for it.
    timer = MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed)
    arm_steps = []
    for step in plan.steps:
        robot_pose, action, objects, hidden = step.robot_pose, step.action, step.objects, step.hidden
        if isinstance(action, Move) and arm_steps:
            break
        if not isinstance(action, Move):
            arm_steps.append(action)
            paths, failed = timer.arm_plan(robot_pose, action, objects, hidden=hidden)
            assert failed is None, (action, failed)
    assert arm_steps and isinstance(arm_steps[0], GraspPlace)
    # Byte for byte the same plan again (the fallback is part of the pure planning call).
    again = plan_view(scene, poses, seen, grasping, banned, options, workspace)[1]
    assert again.to_json(timing=False) == plan.to_json(timing=False)
