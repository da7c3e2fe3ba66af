"""The generalisation suite: seeded random cells and object sets within their stated ranges, the
same for the same index and seed, and valid scene files once the placement rules arrange them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tamp.geometry import Box, Cylinder, Prism, is_convex_ccw
from tamp.placement import random_placement
from tamp.random_cells import SuiteRanges, suite_scene
from tamp.robot_file import load_robot
from tamp.world import scene_from_dict, scene_to_dict
from tests.conftest import ROOT

ROBOT = load_robot(ROOT / "configs/robots/ario.yaml")
R = SuiteRanges()


def _inside(value: float, bounds: tuple[float, float], tol: float = 0.0011) -> bool:
    return bounds[0] - tol <= value <= bounds[1] + tol


def test_a_draw_is_the_same_for_the_same_index_and_seed_and_another_for_another():
    a, b = suite_scene(ROBOT, 3), suite_scene(ROBOT, 3)
    assert scene_to_dict(a) == scene_to_dict(b)
    assert scene_to_dict(suite_scene(ROBOT, 4)) != scene_to_dict(a)
    assert scene_to_dict(suite_scene(ROBOT, 3, seed=1)) != scene_to_dict(a)


def test_forty_draws_stay_within_the_ranges_and_cover_every_shape_class():
    kinds, widths, floors = set(), [], []
    for k in range(40):
        s = suite_scene(ROBOT, k)
        lo, hi = np.asarray(s.workspace.min_m), np.asarray(s.workspace.max_m)
        width, depth, height = hi[1] - lo[1], hi[0] - lo[0], hi[2] - lo[2]
        assert _inside(width, R.width_m) and _inside(depth, R.depth_m) and _inside(height, R.height_m), s.description
        assert _inside(lo[2], R.floor_m), s.description
        assert R.objects[0] <= len(s.objects) <= R.objects[1]
        for o in s.objects:
            kinds.add(type(o.shape))
            assert o.shape.height_m <= height - 0.03 + 1e-9  # it stands under the top board
            if isinstance(o.shape, Prism):
                assert is_convex_ccw(np.asarray(o.shape.footprint_m))
        t = s.target.shape
        tw = 2 * t.radius_m if isinstance(t, Cylinder) else t.size_m[1]
        assert _inside(tw, R.target_width_m) and s.target.pose is None
        widths.append(width)
        floors.append(lo[2])
    assert kinds == {Cylinder, Box, Prism}
    # Spread over the ranges, not stuck at one end.
    assert min(widths) < 0.4 and max(widths) > 0.6 and min(floors) < 0.9 and max(floors) > 0.95


@pytest.mark.parametrize("index", [0, 1, 2])
def test_an_arranged_draw_is_a_valid_scene_file_with_the_target_hidden(index):
    placed = random_placement(suite_scene(ROBOT, index), np.random.default_rng([0, index]))
    assert placed.target.pose is not None
    data = scene_to_dict(placed)
    data["robot"] = str(ROBOT.source)
    # The loader's own rules: every footprint inside the cell, no two overlapping, the target
    # clear of every object.
    again = scene_from_dict(data, "<suite draw>")
    assert scene_to_dict(again)["objects"] == scene_to_dict(placed)["objects"]


def test_tamp_bench_plans_the_suite_as_its_own_draws():
    from tamp.benchmark import TrialSpec, run_trial
    from tamp.world import CONFIG_DIR

    spec = TrialSpec(str(CONFIG_DIR / "robots" / "ario.yaml"), 1, "proposed", 0, 3600.0, 20, max_expansions=3)
    row = run_trial(dataclasses.replace(spec, suite="random"))
    assert row["scene"] == "random" and row["trial"] == 1
    assert row["hidden_poses"] > 0  # a re-placed arrangement with its target hidden, planned
    assert row["nodes_expanded"] == 3
    again = run_trial(dataclasses.replace(spec, suite="random"))
    assert {k: v for k, v in again.items() if k != "planning_time_s"} == {
        k: v for k, v in row.items() if k != "planning_time_s"
    }
