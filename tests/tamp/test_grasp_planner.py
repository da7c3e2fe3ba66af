"""The grasp problem (thesis 4.3) where the target itself stands in the way of clearing it,
checked against every push the object has."""

from __future__ import annotations

import numpy as np

from tamp.benchmark import trial_scene
from tamp.planner import PlanOptions, plan_grasp
from tamp.world import load_scene
from tests.conftest import SAFETY_S, corridor_search


def test_a_box_whose_every_push_would_cross_the_target_is_known_stuck_and_the_grasp_ends_at_once(scene_paths):
    # Scene g, draw 0 of seed 0: the 22 cm box, turned 120 degrees, stands in the target's way from
    # every robot pose, and each of its pushes from each pose would sweep it or the hand over the
    # target, which stays where it is until it is grasped.
    scene = trial_scene(load_scene(scene_paths["g"]), 0, 0, "search")
    search = corridor_search(scene)
    box = [o.id for o in scene.objects].index("box")
    none = np.zeros(scene.workspace.shape[:2], dtype=bool)
    shapes, poses = [search.shapes[box], scene.target.shape], [scene.objects[box].pose, scene.target.pose]
    # every push there is, with the bottles gone: none misses the target, and without it there are some
    assert all(not search.moves.pushes(r, shapes, poses, 0, none) for r in range(search.n_poses))
    assert any(search.moves.pushes(r, shapes[:1], poses[:1], 0, none) for r in range(search.n_poses))
    # so no grasp plan exists; the search proves it within its budget instead of running out of nodes
    plan = plan_grasp(scene, PlanOptions(time_limit_s=SAFETY_S, max_expansions=3000))
    assert not plan.success and plan.grasp["limit"] is None
