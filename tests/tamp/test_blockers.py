"""What the objects in each other's way imply (`tamp.blockers`, the removal bound's `mask_costs`):
tiny tables with hand-computed answers, then the search on scenes where it matters."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tamp.benchmark import trial_scene
from tamp.blockers import prerequisite_moves, self_blocking
from tamp.planner import PlanOptions, plan_scene
from tamp.removal_bound import mask_costs
from tamp.search import Limits, astar
from tamp.world import load_scene
from tests.conftest import SAFETY_S, corridor_search

A, B, C = 1, 2, 4  # bitmasks of objects 0, 1, 2


@pytest.mark.parametrize(
    "table, stuck, moves",
    [
        # object 0 free from pose 0; 1 has 0 in its way from both poses
        (((0, A), (A, A)), 0, (0, 1)),
        # a line seen from every pose: 2 behind 1 behind 0
        (((0, 0), (A, A), (B, B)), 0, (0, 1, 2)),
        # 2 needs 0 and 1 away from pose 0, or only 1 (which needs 0) from pose 1
        (((0, 0), (A, A), (A | B, B)), 0, (0, 1, 2)),
        # 0 and 1 each in the other's way from every pose: neither ever moves; 2 has only 1 in its way
        (((B, B), (A, A), (B, 0)), A | B, (None, None, 0)),
        # ... and from its other pose 2 is out of reach: it waits for 1, which never moves
        (((B, B), (A, A), (B, None)), A | B | C, (None, None, None)),
        # the cycle is broken where a pose reaches 0 past 2 only, which is free: 2, then 0, then 1
        (((B, C), (A, A), (0, 0)), 0, (1, 2, 0)),
        # out of reach from every pose: it never moves, and nothing else depends on it
        (((None, None), (0, 0)), A, (None, 0)),
    ],
)
def test_prerequisites_of_hand_made_blocker_tables(table, stuck, moves):
    assert self_blocking(table) == stuck
    assert prerequisite_moves(table) == moves


def test_weighted_prerequisites_count_each_blocker_at_its_own_time():
    # 2 behind 1 behind 0 from one pose; from the other 2 has 0 alone in its way
    table = ((0, 0), (A, A), (B, A))
    assert prerequisite_moves(table, (10.0, 30.0, 5.0)) == (0, 10.0, 10.0)
    # a heavy blocker: through 1 (30 s, itself after 0) or past 0 (10 s) alone
    assert prerequisite_moves(((0, 0), (A, A), (B, B)), (10.0, 30.0, 5.0)) == (0, 10.0, 40.0)


def test_weighted_set_costs_are_whole_units_rounded_down():
    costs, unseen = mask_costs((0.0, 10.0), (10.0, 30.0), unit=4.0)
    # {0}: 10 s -> 2 units; {1}: 30 + 10 -> 10; {0, 1}: 40 + 0, at least {1}'s -> 10
    assert costs.tolist() == [0, 2, 10, 10] and unseen == 11


def test_the_cost_of_taking_sets_away_is_their_size_plus_the_least_prerequisite_and_never_less_for_more():
    costs, unseen = mask_costs((0, 2, None))
    # {0}: 1; {1}: 1 + 2; {0, 1}: 2 + 0, raised to {1}'s 3; any set with object 2 is never taken away
    assert costs[:4].tolist() == [0, 1, 3, 3]
    assert unseen == 4 and (costs[4:] == unseen).all()
    costs, unseen = mask_costs((0, 0, 0))
    assert costs.tolist() == [bin(m).count("1") for m in range(8)] and unseen == 4


def test_the_bound_keeps_the_optimum_of_the_exhaustive_search_and_expands_fewer_nodes(scene_paths):
    # Scene b's three bottles stand in a line from every robot pose: the last needs two others moved.
    scene = dataclasses.replace(load_scene(scene_paths["b"]), name="line")
    with_bound = corridor_search(scene, sampling=False, placement_step_m=0.07)
    without = corridor_search(scene, sampling=False, placement_step_m=0.07, prerequisite_bound=False)
    start = with_bound.start()
    # fixed times: a bottle's grasp-and-place takes 80 s, so the last needs 160 s of others first
    assert with_bound.ways.prerequisites(start.poses) == ((0, 80, 160), (80, 80, 80))
    k, unit = with_bound.manipulation_counts(start.poses)
    assert k.max() * unit == 240 and with_bound.removal_counts(start.poses).max() == 1
    assert (k * unit >= 80 * with_bound.removal_counts(start.poses)).all()
    limits = Limits(time_limit_s=SAFETY_S, max_depth=6, max_expansions=5000)
    a, b = astar(with_bound, limits), astar(without, limits)
    assert a.success and b.success
    assert sum(e.cost for e in a.edges) == pytest.approx(sum(e.cost for e in b.edges), rel=1e-12)
    assert a.stats.expanded < b.stats.expanded


@pytest.fixture(scope="module")
def pair_in_each_other_s_way(scene_paths):
    """Draw 3 of scene f (seed 0, the thesis's reveal rule): the snack and bottle_1 stand side by
    side at the back, each in the fingers' way to the other from every robot pose; 5 possible
    target poses are behind the snack."""
    return trial_scene(load_scene(scene_paths["f"]).with_reveal_min_area(0), 3, 0, "search")


def test_two_objects_in_each_other_s_way_never_move_in_the_exhaustivecorridor_search(pair_in_each_other_s_way):
    scene = pair_in_each_other_s_way
    names = [o.id for o in scene.objects]
    never = corridor_search(scene).never
    assert [names[k] for k in never.stuck] == ["snack", "bottle_1"]
    assert never.bits.bit_count() == 5
    # The search for all of HT, every placement kept and blind to both checks: in every node it
    # expands the pair stands where it stood and the poses said to be hidden for good stay hidden.
    blind = corridor_search(scene, sampling=False, settle_never_revealed=False, prerequisite_bound=False)
    expanded = []
    result = astar(blind, Limits(time_limit_s=SAFETY_S, max_expansions=300), expanded.append)
    assert not result.success and len(expanded) == 300
    start = scene.objects
    assert all(e.node.poses[k] == start[k].pose for e in expanded for k in never.stuck)
    assert all(e.node.revealed & never.bits == 0 for e in expanded)
    assert max(e.node.revealed.bit_count() for e in expanded) == blind.n_ht - 5
    plan = plan_scene(scene, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=200))
    assert not plan.success and plan.reason.startswith("5 of the 23 possible target poses can never be revealed")
    assert plan.stats["stuck_objects"] == ["snack", "bottle_1"]
    assert plan.partial_revealed == pytest.approx(18 / 23)


def test_a_box_pushed_against_the_side_board_never_moves_again(scene_paths):
    # Draw 0 of scene g, seed 1, the thesis's rule: pushed to the right the box has no push left
    # and grasping it is too wide, so the one pose it then hides can never be revealed.
    scene = trial_scene(load_scene(scene_paths["g"]).with_reveal_min_area(0), 0, 1, "search")
    search = corridor_search(scene)
    box = [o.id for o in scene.objects].index("box")
    pushed = dataclasses.replace(scene.objects[box].pose, x_m=0.765212, y_m=-0.148333, yaw_deg=170.0)
    assert search.ways.movable_alone(box, scene.objects[box].pose)
    assert not search.ways.movable_alone(box, pushed)
    poses = tuple(pushed if k == box else o.pose for k, o in enumerate(scene.objects))
    assert search.ways.prerequisites(poses)[0][box] is None
    assert np.isinf(search.heuristic(dataclasses.replace(search.start(), poses=poses), 0.0, 0.0))
