"""Objects only pushes move (`tamp.push_only`): push graphs with hand-computed answers, then a
draw of scene g where every way of pushing the box keeps some pose hidden."""

from __future__ import annotations

import pytest

from tamp.benchmark import trial_scene
from tamp.geometry import Pose2
from tamp.planner import PlanOptions, plan_scene
from tamp.push_only import least_left, pushes_clear
from tamp.world import load_scene
from tests.conftest import SAFETY_S

S, A, B, C = (Pose2(0.8, y, 0.0) for y in (0.0, 0.1, -0.1, 0.2))
HIDDEN = {S: 0b111, A: 0b011, B: 0b001, C: 0b100}


def _moves(graph, blocked_by=None):
    """Push ends per pose; `blocked_by`: (pose, bit) pushes from pose need that pose revealed."""

    def moves(pose, left):
        if blocked_by and pose == blocked_by[0] and left & blocked_by[1]:
            return ()
        return graph.get(pose, ())

    return moves


@pytest.mark.parametrize(
    "graph, blocked_by, left",
    [
        ({}, None, 0b111),  # never pushed: all it hides stays hidden
        ({S: (A,), A: (B,)}, None, 0b001),  # the way S -> A -> B still hides pose 0 all along
        ({S: (A,), A: (B,), B: (C,)}, None, 0),  # ... and C does not hide it: a way reveals all
        ({S: (A, C)}, None, 0b100),  # A still hides poses 0-1, C only pose 2: one stays hidden
        ({S: (A,), A: None}, None, 0),  # at A the fingers close on it: it can go anywhere
        # from A the push to B sweeps pose 1, hidden all along the way there: blocked, 2 poses stay
        ({S: (A,), A: (B,), B: (C,)}, (A, 0b010), 0b011),
    ],
)
def test_the_fewest_poses_a_sequence_of_pushes_keeps_hidden(graph, blocked_by, left):
    moves = _moves(graph, blocked_by)
    assert least_left(S, HIDDEN[S], moves, HIDDEN.__getitem__) == left
    assert pushes_clear(S, HIDDEN[S], moves, HIDDEN.__getitem__) == (left == 0)
    # poses revealed before the first push do not count
    assert least_left(S, HIDDEN[S] & ~left, moves, HIDDEN.__getitem__) == 0


def test_every_way_of_pushing_g_s_box_keeps_some_pose_hidden(scene_paths):
    # Draw 5 of scene g, seed 1, the robot file's reveal rule: the box is too wide to grasp and
    # each of its pushes, to either side and on, ends where it hides some pose it hid before.
    scene = trial_scene(load_scene(scene_paths["g"]), 5, 1, "search")
    plan = plan_scene(scene, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=2000))
    n = plan.stats["hidden_poses"]
    given_up = plan.stats["hidden_poses_never_revealed"]
    assert not plan.success and plan.stats["stuck_objects"] == [] and 0 < given_up < 10
    assert "box can only be pushed, and every way of pushing keeps some hidden" in plan.reason
    # the plan for the rest reveals all of it within the budget
    assert plan.stats["nodes_expanded"] < 2000
    assert plan.partial_revealed == pytest.approx(1 - given_up / n)
