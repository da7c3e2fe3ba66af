"""The world model over views: space seen empty is confirmed by the cloud's depth, so what
perception missed (a sliver of the target, an object) is not taken for seen empty, nor the space just
behind its surface."""

from __future__ import annotations

import dataclasses

from perception.tracker import WorldTracker
from tamp.benchmark import trial_scene
from tamp.geometry import Pose2
from tamp.problem import visibility_model
from tamp.world import RobotPoses, load_scene
from tests.conftest import ROOT, head_view


def test_space_behind_what_perception_missed_is_not_seen_empty():
    truth = trial_scene(load_scene(ROOT / "configs/scenes/a.yaml"), 0, 0, "grasp")  # the target in view
    base = Pose2(0.0, 0.0, 0.0)
    frame, T, template = head_view(truth, base)
    tracker = WorldTracker(template, 0, 0.08)
    _, scene, _, _ = tracker.perceive(frame.points, frame.rgb, T)
    # Perception "misses" the target and one object: the model alone would see through them.
    missed = dataclasses.replace(scene, objects=scene.objects[1:], target=dataclasses.replace(scene.target, pose=None))
    model_only = WorldTracker(template, 0, 0.08)
    model_only.workspace, model_only.poses = tracker.workspace, tracker.poses
    seen_model = model_only.look(missed, base)
    seen_data = tracker.look(missed, base, frame.points, T)
    # Ground truth: the visibility model with every true object and the target (it agrees with
    # exact ray casting on every voxel, tests/tamp/test_visibility.py).
    vis = visibility_model(truth, RobotPoses((base,), 0))
    true_seen = vis.view(
        0, [(o.shape, o.pose) for o in truth.objects] + [(truth.target.shape, truth.target.pose)]
    ).visible
    false_model = int((seen_model & ~true_seen).sum())
    false_data = int((seen_data & ~true_seen).sum())
    assert false_model > 100  # the model alone takes the missed object's and the target's space for seen
    assert false_data < 0.04 * false_model  # what is left: voxels whose pixel is at a silhouette edge
    # and the data keeps what was truly seen
    assert (seen_data & true_seen).sum() >= 0.97 * (seen_model & true_seen).sum()
