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


def _visible_pixels(truth, without: str, base) -> int:
    """Pixels where the object `without` is what the camera sees: the exact render with it
    against the render without it (the renderer's rays, not the tracker's model)."""
    import numpy as np

    from perception.render import T_world_optical, camera_for, render_items

    def depth(scene):
        items = render_items([(o.id, o.shape, o.pose) for o in scene.objects], (scene.target.shape, scene.target.pose))
        T = T_world_optical(scene.robot.head_camera, base)
        return camera_for(scene.robot.head_camera, scene.workspace, items).render(T, np.random.default_rng(0)).points

    rest = dataclasses.replace(truth, objects=tuple(o for o in truth.objects if o.id != without))
    a, b = depth(truth)[..., 2], depth(rest)[..., 2]
    return int((np.isfinite(a) & ~(np.abs(a - b) < 0.01)).sum())


def test_an_object_a_later_view_cannot_see_stays_until_a_view_sees_through_its_place():
    # A small bottle stands behind a large one: the robot pose on one side sees it, the one on the
    # other side does not. An arm planned in the second view's world alone would sweep through it.
    from tamp.footprint_distance import footprint_distance
    from tamp.geometry import Cylinder
    from tamp.problem import build_problem
    from tamp.world import SceneObject, Target

    a = load_scene(ROOT / "configs/scenes/a.yaml")
    big = SceneObject("big", Cylinder(0.045, 0.22), Pose2(0.70, 0.0, 0.0))
    small = SceneObject("small", Cylinder(0.025, 0.15), Pose2(0.84, 0.04, 0.0))
    truth = dataclasses.replace(a, objects=(big, small), target=Target(a.target.shape, Pose2(0.90, -0.20, 0.0)))
    sees, hidden = build_problem(truth).robot_poses.poses[0], build_problem(truth).robot_poses.poses[2]
    assert _visible_pixels(truth, "small", sees) > 1000 and _visible_pixels(truth, "small", hidden) == 0

    def view(tracker, world, base):
        frame, T, _ = head_view(world, base)
        _, scene, _, _ = tracker.perceive(frame.points, frame.rgb, T)
        tracker.look(scene, base, frame.points, T)
        tracker.remember([(o.shape, o.pose) for o in scene.objects])
        return scene

    def near(scene, obj):
        return [o for o in scene.objects if footprint_distance(o.shape, o.pose, obj.shape, obj.pose) < 0.01]

    _, _, template = head_view(truth, sees)
    tracker = WorldTracker(template, 0, 0.08)
    first = view(tracker, truth, sees)
    assert len(first.objects) == 2 and near(first, small)
    later = view(tracker, truth, hidden)
    assert len(later.objects) == 2 and near(later, small) == near(first, small)  # kept where it was seen
    alone = WorldTracker(template, 0, 0.08)
    assert len(view(alone, truth, hidden).objects) == 1  # what that view gives by itself
    # Taken away: a view that cannot see its place keeps it, one that sees through its place drops it.
    gone = dataclasses.replace(truth, objects=(big,))
    assert len(view(tracker, gone, hidden).objects) == 2
    assert len(view(tracker, gone, sees).objects) == 1
