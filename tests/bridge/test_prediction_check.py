"""The check after each action: the plan's predicted objects matched to the observed ones."""

from __future__ import annotations

from bridge.executor import predicted_after
from bridge.prediction_check import match_prediction
from tamp.actions import GraspPlace, Move, PushAside
from tamp.geometry import Box, Cylinder, Pose2
from tamp.plan import PlanStep

BOTTLE, BOX = Cylinder(0.033, 0.22), Box((0.1, 0.2, 0.15))


def test_observed_objects_come_back_in_the_plans_order_with_their_observed_poses():
    predicted = ((BOTTLE, Pose2(0.70, 0.00)), (BOX, Pose2(0.85, 0.10)))
    observed = [(BOX, Pose2(0.851, 0.095)), (BOTTLE, Pose2(0.705, -0.004))]  # perception's order, a few mm off
    match = match_prediction(predicted, observed, 0.02)
    assert match.objects == (observed[1], observed[0])


def test_an_object_off_by_more_than_the_tolerance_or_a_missing_one_is_a_deviation():
    predicted = ((BOTTLE, Pose2(0.70, 0.00)), (BOX, Pose2(0.85, 0.10)))
    off = [(BOTTLE, Pose2(0.70, 0.00)), (BOX, Pose2(0.85, 0.125))]  # 25 mm, by hand
    m = match_prediction(predicted, off, 0.02)
    assert m.objects is None and m.reason == "an object is 25 mm from its predicted pose"
    assert match_prediction(predicted, off, 0.03).objects is not None
    m = match_prediction(predicted, off[:1], 0.02)
    assert m.objects is None and m.reason == "1 objects seen, the plan expects 2"


def test_the_prediction_after_an_action_moves_only_its_object():
    objects = ((BOTTLE, Pose2(0.70, 0.00)), (BOX, Pose2(0.85, 0.10)))
    place = GraspPlace(0, Pose2(0.72, -0.2, 0.0))
    assert predicted_after(PlanStep(0, place, objects)) == ((BOTTLE, place.place), objects[1])
    push = PushAside(1, 1, 15.0, Pose2(0.83, 0.18, 10.0))
    assert predicted_after(PlanStep(0, push, objects)) == (objects[0], (BOX, push.to))
    assert predicted_after(PlanStep(0, Move(1), objects)) == objects
