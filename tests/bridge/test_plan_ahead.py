"""Which plan the runtime follows when a later arm action of a plan has no motion plan.

The planning calls and the motion check are stand-ins here (this is the layer above them); the
closed loop over the real planner and motion layer is `benchmarks/closed_loop.py`."""

from __future__ import annotations

import pytest

from bridge.planning_call import plan_ahead
from tamp.actions import GraspPlace, Move
from tamp.errors import NoPlanFound
from tamp.geometry import Pose2
from tamp.plan import Plan, PlanStep


def _plan(*actions, grasping: bool = False, reason: str | None = None) -> Plan:
    steps = tuple(PlanStep(0, a, ()) for a in actions)
    return Plan(
        "s",
        "proposed",
        "fixed",
        0,
        bool(actions),
        reason,
        None,
        (),
        grasp={"success": bool(actions), "reason": reason} if grasping else None,
        steps=() if grasping else steps,
        grasp_steps=steps if grasping else (),
    )


MOVE, PLACE_1, PLACE_2 = Move(2), GraspPlace(0, Pose2(0.7, 0.1, 0.0)), GraspPlace(1, Pose2(0.7, -0.1, 0.0))


class Calls:
    """Planning calls answering in turn; the motion check refuses the actions in `refused`."""

    def __init__(self, answers, refused=()):
        self.answers, self.refused, self.banned = list(answers), set(refused), []

    def plan(self) -> Plan:
        answer = self.answers.pop(0)
        if isinstance(answer, Exception):
            raise answer
        return answer

    def infeasible_at(self, steps) -> int | None:
        for i, s in enumerate(steps[1:], start=1):
            if s.action in self.refused:
                self.banned.append(s.action)
                return i
        return None


@pytest.mark.parametrize("grasping", [False, True])
def test_a_plan_whose_later_actions_all_have_motions_is_followed_whole(grasping):
    calls = Calls([_plan(MOVE, PLACE_1, grasping=grasping)])
    followed = plan_ahead(calls.plan, calls.infeasible_at, grasping, tries=3)
    steps = followed.plan.grasp_steps if grasping else followed.plan.steps
    assert [s.action for s in steps] == [MOVE, PLACE_1]
    assert followed.calls == 1 and followed.note is None and calls.banned == []


def test_a_plan_is_made_again_without_the_action_found_infeasible():
    calls = Calls([_plan(MOVE, PLACE_1), _plan(MOVE, PLACE_2)], refused={PLACE_1})
    followed = plan_ahead(calls.plan, calls.infeasible_at, False, tries=3)
    assert [s.action for s in followed.plan.steps] == [MOVE, PLACE_2]
    assert followed.calls == 2 and followed.note is None and calls.banned == [PLACE_1]


@pytest.mark.parametrize("grasping", [False, True])
@pytest.mark.parametrize(
    "second", [_plan(reason="no action sequence"), NoPlanFound("time limit of 5 s reached")], ids=["empty", "raises"]
)
def test_when_the_plans_without_it_leave_nothing_to_do_the_first_is_followed_up_to_it(grasping, second):
    """Random draw 0: the grasp plan's second action had no motion in the predicted world and the
    plan made without it had nothing to do; the robot stopped although it could move to pose 2."""
    second = _plan(grasping=grasping, reason=second.reason) if isinstance(second, Plan) else second
    calls = Calls([_plan(MOVE, PLACE_1, PLACE_2, grasping=grasping), second], refused={PLACE_1})
    followed = plan_ahead(calls.plan, calls.infeasible_at, grasping, tries=3)
    steps = followed.plan.grasp_steps if grasping else followed.plan.steps
    assert [s.action for s in steps] == [MOVE]
    assert followed.calls == 2 and "leave nothing to do" in followed.note


def test_after_the_tries_the_last_plan_is_followed_as_it_is():
    calls = Calls([_plan(MOVE, PLACE_1), _plan(MOVE, PLACE_1), _plan(MOVE, PLACE_1)], refused={PLACE_1})
    followed = plan_ahead(calls.plan, calls.infeasible_at, False, tries=2)
    assert [s.action for s in followed.plan.steps] == [MOVE, PLACE_1]
    assert followed.calls == 3 and followed.note is None


def test_a_first_call_without_a_plan_ends_the_run():
    calls = Calls([NoPlanFound("nothing")])
    with pytest.raises(NoPlanFound):
        plan_ahead(calls.plan, calls.infeasible_at, False, tries=3)
