"""Seeded re-placement of scenes for benchmark trials (thesis 5.2)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tamp.benchmark import TrialSpec, run_trial, summarise, trial_scene
from tamp.footprint_distance import footprint_distance
from tamp.placement import random_placement
from tamp.planner import target_index
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import BUDGET, SAFETY_S


@pytest.mark.parametrize("name", ["b", "g", "i"])
@pytest.mark.parametrize("jitter", [True, False])
def test_re_placement_keeps_the_rules(scene_paths, name, jitter):
    scene = load_scene(scene_paths[name])
    if not jitter:
        scene = dataclasses.replace(scene, placement=dataclasses.replace(scene.placement, jitter_m=0.0))
    gap_lo, gap_hi = scene.placement.gap_m
    for seed in range(3):
        placed = random_placement(scene, np.random.default_rng(seed))
        assert [o.id for o in placed.objects] == [o.id for o in scene.objects]
        dists = [
            [footprint_distance(a.shape, a.pose, b.shape, b.pose) for b in placed.objects if b is not a]
            for a in placed.objects
        ]
        assert min(min(d) for d in dists) >= gap_lo - 1e-9
        if jitter:
            for a, b in zip(placed.objects, scene.objects):
                assert abs(a.pose.x_m - b.pose.x_m) <= 0.03 + 1e-9 and abs(a.pose.y_m - b.pose.y_m) <= 0.03 + 1e-9
        else:
            assert all(min(d) <= gap_hi + 1e-9 for d in dists)
        problem = build_problem(placed)
        objs = problem.objects()
        assert all(problem.visibility.object_seen(problem.robot_poses.start, objs, i) for i in range(len(objs)))
        assert target_index(problem) is not None  # the target stands at a possible hidden pose
        assert (
            min(footprint_distance(placed.target.shape, placed.target.pose, o.shape, o.pose) for o in placed.objects)
            >= gap_lo - 1e-9
        )


def test_same_seed_same_placement(scene_paths):
    scene = load_scene(scene_paths["e"])
    assert trial_scene(scene, 3, 7, "search") == trial_scene(scene, 3, 7, "search")
    assert trial_scene(scene, 3, 7, "search") != trial_scene(scene, 4, 7, "search")


def test_grasp_mode_target_is_visible(scene_paths):
    scene = trial_scene(load_scene(scene_paths["a"]), 0, 0, "grasp")
    problem = build_problem(dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=None)))
    objs = problem.objects() + [(scene.target.shape, scene.target.pose)]
    assert problem.visibility.object_seen(problem.robot_poses.start, objs, len(objs) - 1)


def test_trial_rows_and_table(scene_paths):
    rows = [
        run_trial(TrialSpec(str(scene_paths["a"]), t, p, 0, SAFETY_S, 20, max_expansions=BUDGET))
        for t in range(2)
        for p in ("proposed", "greedy")
    ]
    assert all(r["success"] for r in rows)
    table = summarise(rows, ["proposed", "greedy"])
    assert "| a | 2 / 2 | 2 / 2 |" in table and "| all | 2 / 2 | 2 / 2 |" in table
    med = np.median([r["expected_time_s"] for r in rows if r["planner"] == "proposed"])
    assert "| a | proposed |" in table and f"{med:.1f}" in table
    # A failed row counts in the denominator only.
    failed = dict(rows[0], success=False, expected_time_s=None)
    assert "| a | 1 / 2 |" in summarise([failed, rows[2]], ["proposed"])
    grasp = run_trial(
        TrialSpec(str(scene_paths["a"]), 0, "proposed", 0, SAFETY_S, 20, mode="grasp", max_expansions=BUDGET)
    )
    assert grasp["success"] and grasp["grasp_time_s"] >= 80.0 and math.isfinite(grasp["planning_time_s"])


def test_a_scene_that_admits_no_draw_says_why_in_one_line(scene_paths):
    from tamp.placement import PlacementFailed
    from tamp.world import Workspace

    scene = load_scene(scene_paths["h"])
    ws = scene.workspace
    narrow = Workspace(ws.min_m, (ws.max_m[0], ws.min_m[1] + 0.15, ws.max_m[2]), ws.voxel_m)  # 15 cm: 5 bottles cannot
    with pytest.raises(PlacementFailed) as failed:
        random_placement(dataclasses.replace(scene, workspace=narrow), np.random.default_rng(0), max_tries=20)
    message = str(failed.value)
    assert "\n" not in message
    assert "no placement found in 20 tries: not every object fits inside the cell with the gap rule (20)" in message


def test_a_redraw_that_accepts_nothing_names_what_it_refused(scene_paths):
    from tamp.benchmark import redraw_until
    from tamp.placement import PlacementFailed

    with pytest.raises(PlacementFailed, match="in all 3 re-placements the target could not be grasped"):
        redraw_until(load_scene(scene_paths["a"]), 0, 0, lambda scene: False, tries=3)
