"""The collector's policy around a plan changes no plan and leaves nothing frozen behind."""

from __future__ import annotations

import gc

from tamp.heap import settled_heap
from tamp.planner import PlanOptions, plan_scene
from tamp.world import load_scene


def test_a_plan_made_in_a_settled_heap_is_the_same_and_the_heap_is_released(scene_paths):
    scene = load_scene(scene_paths["c"])
    options = PlanOptions("proposed", "fixed", 60.0, 20, 0, max_expansions=300)
    plain = plan_scene(scene, options).to_json(timing=False)
    with settled_heap():
        assert gc.get_freeze_count() > 0  # what lived before is out of the collector's scans
        settled = plan_scene(scene, options).to_json(timing=False)
    assert settled == plain
    assert gc.get_freeze_count() == 0
