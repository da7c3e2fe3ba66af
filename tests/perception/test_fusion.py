"""An object's points across views: a box a placed bottle now hides in part keeps the model the
earlier view gave it, and an object the robot moved keeps none of its old points. Checked
against the true footprint's corners of rendered scenes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception.tracker import WorldTracker
from tamp.footprint_distance import footprint_distance
from tamp.geometry import Box, Cylinder, Pose2, footprint_polygon
from tamp.problem import build_problem
from tamp.world import SceneObject, Target, load_scene
from tests.conftest import ROOT, head_view

BOX = Box((0.074, 0.074, 0.118))
BOTTLE = Cylinder(0.045, 0.20)


def _scene(*objects):
    a = load_scene(ROOT / "configs/scenes/a.yaml")
    return dataclasses.replace(a, objects=tuple(objects), target=Target(a.target.shape, Pose2(0.90, -0.25, 0.0)))


def _corner_miss_m(scene, true_box: SceneObject) -> float:
    """How far the true box's farthest corner lies outside the model perception gave it."""
    (model,) = [o for o in scene.objects if footprint_distance(o.shape, o.pose, true_box.shape, true_box.pose) < 0.005]
    dot = Cylinder(1e-5, 0.1)
    corners = footprint_polygon(true_box.shape, true_box.pose)
    return max(footprint_distance(dot, Pose2(x, y, 0.0), model.shape, model.pose) for x, y in corners)


def _view(tracker: WorldTracker, truth, base):
    frame, T, _ = head_view(truth, base)
    _, scene, _, _ = tracker.perceive(frame.points, frame.rgb, T)
    tracker.look(scene, base, frame.points, T)
    return scene


@pytest.mark.parametrize(
    ("box_pose", "bottle_xy"), [((0.85, 0.05, 55.0), (0.74, 0.03)), ((0.86, 0.0, 40.0), (0.74, 0.03))]
)
def test_a_box_a_placed_bottle_hides_in_part_keeps_its_whole_model(box_pose, bottle_xy):
    box = SceneObject("box", BOX, Pose2(*box_pose))
    bottle = SceneObject("bottle", BOTTLE, Pose2(*bottle_xy, 0.0))
    alone, hidden = _scene(box), _scene(box, bottle)
    base = build_problem(alone).robot_poses.poses[1]
    tracker = WorldTracker(alone, 0, 0.08)
    first = _view(tracker, alone, base)
    assert _corner_miss_m(first, box) < 0.002
    # The robot put the bottle in front of the box: the world model has both where they stand.
    tracker.remember([(o.shape, o.pose) for o in first.objects] + [(bottle.shape, bottle.pose)])
    fused = _view(tracker, hidden, base)
    single = _view(WorldTracker(hidden, 0, 0.08), hidden, base)
    assert _corner_miss_m(single, box) > 0.04  # from this view alone the box's far half is missing
    assert _corner_miss_m(fused, box) < 0.002


def _box_moved(to_y_m: float, told: bool):
    """A box seen at y = 0.05, then moved to `to_y_m` (the tracker told where, or not): the model
    the second view gives of it, and the true box."""
    old = SceneObject("box", BOX, Pose2(0.80, 0.05, 30.0))
    new = dataclasses.replace(old, pose=Pose2(0.80, to_y_m, 30.0))
    before, after = _scene(old), _scene(new)
    base = build_problem(before).robot_poses.poses[1]
    tracker = WorldTracker(before, 0, 0.08)
    first = _view(tracker, before, base)
    tracker.remember([(new.shape, new.pose)] if told else [(o.shape, o.pose) for o in first.objects])
    models = _view(tracker, after, base).objects
    (model,) = [o for o in models if footprint_distance(o.shape, o.pose, new.shape, new.pose) < 0.005]
    return model, new


def test_an_object_the_robot_moved_keeps_none_of_its_old_points():
    model, new = _box_moved(-0.08, told=True)  # the tracker is told where the action put it
    assert _corner_miss_m(_scene(model), new) < 0.002
    assert np.hypot(model.pose.x_m - new.pose.x_m, model.pose.y_m - new.pose.y_m) < 0.005


def test_an_object_knocked_aside_unseen_by_the_plan_is_not_dragged_back_by_its_old_points():
    # Nothing told the tracker: the view sees through where the old points were, so they go.
    model, new = _box_moved(-0.02, told=False)
    assert np.hypot(model.pose.x_m - new.pose.x_m, model.pose.y_m - new.pose.y_m) < 0.005


def test_a_box_a_bottle_splits_in_two_stays_one_box_view_after_view():
    # Random draw 20's box and the bottle the robot placed in front of its middle: from
    # candidate 2 the box shows a sliver either side of the bottle, two clusters that both
    # continue the box. Fitted each with the box's points, the box was kept twice, and the next
    # view's slivers, continuing two objects, became two thin prisms a held object then touched.
    box = SceneObject("box", Box((0.102, 0.091, 0.113)), Pose2(0.834, 0.004, 160.0))
    bottle = SceneObject("bottle", Cylinder(0.04, 0.183), Pose2(0.72, -0.01, 0.0))
    alone, hidden = _scene(box), _scene(box, bottle)
    base = build_problem(alone).robot_poses.poses[2]
    single = _view(WorldTracker(hidden, 0, 0.08), hidden, base)
    slivers = [o for o in single.objects if footprint_distance(o.shape, o.pose, box.shape, box.pose) <= 0.0]
    assert len(slivers) == 2  # what this view alone makes of the box
    tracker = WorldTracker(alone, 0, 0.08)
    first = _view(tracker, alone, base)
    tracker.remember([(o.shape, o.pose) for o in first.objects] + [(bottle.shape, bottle.pose)])
    for _ in range(3):
        scene = _view(tracker, hidden, base)
        assert len([o for o in scene.objects if footprint_distance(o.shape, o.pose, box.shape, box.pose) <= 0.0]) == 1
        assert _corner_miss_m(scene, box) < 0.002
        tracker.remember([(o.shape, o.pose) for o in scene.objects])
