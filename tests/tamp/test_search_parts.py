"""Parts of the search problem checked against brute force: ACS updates, the removal bound, access."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from tamp.actions import BLOCKED, MANIPULABLE, OUT_OF_REACH
from tamp.corridor_reach import CorridorReach
from tamp.geometry import Cylinder, Pose2
from tamp.grasp_planner import GraspNode, GraspSearch
from tamp.manipulation import ArmGeometry
from tamp.planner import fixed_times
from tamp.problem import build_problem
from tamp.search import Limits, astar
from tamp.search_planner import ObjectSearch, SearchOptions
from tamp.world import SceneObject, Target, load_scene
from tests.conftest import BUDGET, SAFETY_S


def _search(scene, **kw):
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    reach = CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    return ObjectSearch(problem, fixed_times(scene.robot), reach, arm, SearchOptions(**kw))


@pytest.mark.parametrize("name", ["b", "g", "h"])
def test_acs_from_the_parent_equals_the_full_check(scene_paths, name):
    search = _search(load_scene(scene_paths[name]))
    node = search.start()
    checked = 0
    for j in range(len(search.shapes)):
        for r in range(search.n_poses):
            rel = search.arm.grasp(search.problem.robot_poses.poses[r], search.shapes[j], node.poses[j])
            if rel is None:
                continue
            base = search._acs_without(node.poses, j, node.revealed)
            hidden = search.hidden_cells(node.revealed)
            placed = search.moves.placements(r, search.shapes, node.poses, j, rel, hidden)[:40]
            # All placements in one batched question, each against the full check of its own; the
            # placements come from pose r, so their column from r needs no asking.
            batched = search._acs_moved(base, node.poses, j, placed, node.revealed)
            assert search._acs_moved(base, node.poses, j, placed, node.revealed, placed_from=r) == batched
            assert len(batched) == len(placed)
            for pose, acs in zip(placed, batched):
                poses = node.poses[:j] + (pose,) + node.poses[j + 1 :]
                assert acs == search.accessibility_state(poses, node.revealed)
                checked += 1
    assert checked > 20


def _removal_brute_force(search, poses):
    """k_min by enumerating every subset of objects taken away, from every candidate pose."""
    n = len(poses)
    brute = np.full(search.n_ht, 10_000)
    for size in range(n + 1):
        for removed in itertools.combinations(range(n), size):
            keep = [(s, p) for i, (s, p) in enumerate(zip(search.shapes, poses)) if i not in removed]
            for r in range(search.n_poses):
                seen = search.problem.hidden.revealed(search.problem.visibility.view(r, keep).visible)
                brute[seen] = np.minimum(brute[seen], size)
    return brute


@pytest.mark.parametrize("name", ["b", "e"])
def test_removal_bound_equals_subset_enumeration_under_the_thesis_rule(scene_paths, name):
    search = _search(load_scene(scene_paths[name]).with_reveal_min_area(0.0))
    poses = search.start().poses
    k = search.removal_counts(poses)
    assert np.array_equal(np.minimum(k, 10_000), _removal_brute_force(search, poses))


@pytest.mark.parametrize("name", ["b", "e"])
def test_removal_bound_is_a_lower_bound_when_a_pose_needs_several_cells(scene_paths, name):
    search = _search(load_scene(scene_paths[name]))
    assert not search.problem.hidden.thesis_rule
    poses = search.start().poses
    k = np.minimum(search.removal_counts(poses), 10_000)
    brute = _removal_brute_force(search, poses)
    assert (k <= brute).all()
    # Tight where it matters: poses seen as the shelf stands, and most others.
    assert np.array_equal(k[brute == 0], brute[brute == 0])
    assert (k == brute).mean() > 0.8
    assert (k > 0).any()


def test_corridor_access_classes(scene_paths):
    scene = load_scene(scene_paths["g"])
    search = _search(scene)
    reach, none = search.reach, np.zeros(scene.workspace.shape[:2], dtype=bool)
    bottle = Cylinder(0.033, 0.22)
    front, behind, aside = Pose2(0.70, 0.0, 0.0), Pose2(0.85, 0.0, 0.0), Pose2(0.85, 0.17, 0.0)
    # From the middle pose the approach to (0.85, 0) runs through (0.70, 0).
    assert reach.access(1, bottle, behind, [(bottle, front)], none) == BLOCKED
    assert reach.access(1, bottle, aside, [(bottle, front)], none) == MANIPULABLE
    assert reach.access(1, bottle, front, [(bottle, behind)], none) == MANIPULABLE
    # Hidden cells in the corridor block it too.
    hidden = np.zeros_like(none)
    hidden[5, 27] = True  # x = 0.69, y = 0.0
    assert reach.access(1, bottle, behind, [], hidden) == BLOCKED
    far = dataclasses.replace(search.arm, reach_max_m=0.5)
    assert (
        CorridorReach(scene.workspace, far, search.problem.robot_poses.poses).access(1, bottle, behind, [], none)
        == OUT_OF_REACH
    )


def test_a_push_needs_clear_only_the_way_its_hand_sweeps(scene_paths):
    # g's box pushed clockwise from the left pose: the closed hand enters at its left side and the
    # shoulder sweeps it along the arc, beside the box. A bottle straight in front of where the box
    # ends stays out of that sweep; one in front of the hand's way does not. The motion layer,
    # planning the push itself, agrees on both.
    from motion.timing import MotionTimes
    from tamp.actions import PushAside

    scene = load_scene(scene_paths["g"])
    search = _search(scene)
    reach, none = search.reach, np.zeros(scene.workspace.shape[:2], dtype=bool)
    box = next(o for o in scene.objects if o.id == "box")
    robot = search.problem.robot_poses.poses[0]
    path = search.arm.push_path(robot, box.shape, box.pose, -1, 10.0)
    timer = MotionTimes.from_spec(scene.robot, search.problem.robot_poses.poses, scene.workspace, 0)
    push = PushAside(1, -1, 10.0, path[-1])
    bottle = Cylinder(0.033, 0.22)
    ahead = Pose2(0.68, round(path[-1].y_m, 3), 0.0)
    in_the_way = Pose2(0.70, 0.15, 0.0)
    assert reach.push_clear(0, box.shape, box.pose, -1, path, [], none)
    assert reach.push_clear(0, box.shape, box.pose, -1, path, [(bottle, ahead)], none)
    assert timer.arm_plan(0, push, ((bottle, ahead), (box.shape, box.pose)))[1] is None
    assert not reach.push_clear(0, box.shape, box.pose, -1, path, [(bottle, in_the_way)], none)
    assert timer.arm_plan(0, push, ((bottle, in_the_way), (box.shape, box.pose)))[1] is not None


def test_a_wide_object_is_also_pushed_as_far_as_the_shelf_allows(scene_paths):
    # g's box, alone: besides the fixed 10, 15, ... deg, each way the push that ends 1 cm short of
    # the side board, in whole degrees: the largest angle whose arc stays inside, by brute force.
    from tamp.corridor_reach import PUSH_BOARD_MARGIN_M
    from tamp.world import inside_workspace

    scene = load_scene(scene_paths["g"])
    box = next(o for o in scene.objects if o.id == "box")
    scene = dataclasses.replace(scene, objects=(box,))
    search = _search(scene)
    none = np.zeros(scene.workspace.shape[:2], dtype=bool)
    checked = 0
    for r in range(search.n_poses):
        robot = search.problem.robot_poses.poses[r]
        pushes = search.moves.pushes(r, search.shapes, (box.pose,), 0, none)
        for direction in (1, -1):
            inside = [
                a
                for a in range(10, 41)
                if all(
                    inside_workspace(scene.workspace, box.shape, p, PUSH_BOARD_MARGIN_M)
                    for p in search.arm.push_path(robot, box.shape, box.pose, direction, float(a))
                )
            ]
            angles = {p.angle_deg for p in pushes if p.direction == direction}
            if not angles:
                continue  # the hand cannot enter beside it from this pose (a side board)
            assert inside and max(inside) in angles and max(inside) not in search.arm.push_angles_deg
            assert all(a <= max(inside) for a in angles)
            checked += 1
    assert checked >= 2


def _grasp_time(scene, objects, target_pose):
    scene = dataclasses.replace(scene, objects=tuple(objects), target=Target(scene.target.shape, None))
    search = _search(scene, placement_step_m=0.06)
    gs = GraspSearch(search, scene.target.shape, search.timer, search.reach, search.arm)
    start = GraspNode(search.problem.robot_poses.start, tuple(o.pose for o in objects) + (target_pose,))
    result = astar(gs.with_start(start), Limits(time_limit_s=SAFETY_S, max_expansions=BUDGET))
    assert result.success
    return sum(e.time_s for e in result.edges), [type(e.action).__name__ for e in result.edges]


def test_grasp_planner_known_optima(scene_paths):
    scene = load_scene(scene_paths["g"])
    bottle = Cylinder(0.033, 0.22)
    target = Pose2(0.90, 0.0, 0.0)
    # Nothing in the way: grasp it (80 s).
    assert _grasp_time(scene, [SceneObject("b", bottle, Pose2(0.70, 0.2, 0.0))], target) == (80.0, ["GraspTarget"])
    # A bottle at (0.76, 0) in front of it: from the side poses (y = +-0.1375) the line from the
    # shoulder to the target passes x = 0.76 at |y| = 0.1375 (0.14 / 0.75) = 0.026 m, well inside
    # the 0.14 m palm corridor, so it blocks from every pose and no move helps:
    # grasp-and-place it (80 s), then grasp the target (80 s).
    assert _grasp_time(scene, [SceneObject("b", bottle, Pose2(0.76, 0.0, 0.0))], target) == (
        160.0,
        ["GraspPlace", "GraspTarget"],
    )
    # Beside the approach from the start but in the way of the others: no manipulation at all.
    assert _grasp_time(scene, [SceneObject("b", bottle, Pose2(0.80, 0.12, 0.0))], target) == (80.0, ["GraspTarget"])


@pytest.mark.parametrize("rule", ["thesis", "robot file"])
@pytest.mark.parametrize("name", ["c", "i"])
def test_compiled_removal_counts_equal_the_numpy_counts(scene_paths, name, rule, monkeypatch):
    from tamp import removal_bound

    scene = load_scene(scene_paths[name])
    scene = scene.with_reveal_min_area(0.0) if rule == "thesis" else scene
    rng = np.random.default_rng(23)
    n = len(scene.objects)
    # Arrangements a search meets: objects taken out of the shelf, one or more at a time.
    kept = [range(n)] + [sorted(rng.choice(n, size=int(rng.integers(1, n)), replace=False).tolist()) for _ in range(12)]

    def counts() -> list[np.ndarray]:
        search = _search(scene)
        start = search.start().poses
        return [
            search.removal.counts(tuple(start[i] for i in ks), [(search.shapes[i], start[i]) for i in ks])
            for ks in kept
        ]

    compiled = counts()
    monkeypatch.setattr(removal_bound, "_compiled", None)
    expected = counts()
    assert all(np.array_equal(a, b) for a, b in zip(compiled, expected))
    assert any(int((a > 0).sum()) for a in compiled)


@pytest.mark.parametrize("name", ["a", "h"])
def test_a_robot_that_looks_once_it_has_put_an_object_down_puts_it_only_where_no_target_can_stand(scene_paths, name):
    # The thesis's robot looks while it holds the object, and may put it where that view saw no
    # target; one that looks only after putting it down may put it only where no pose is still
    # possible, and the action reveals what that later view sees.
    from tamp.actions import GraspPlace

    scene = load_scene(scene_paths[name])
    after, held = _search(scene, sampling=False, view_while_holding=False), _search(scene, sampling=False)
    start = after.start()
    hidden = after.hidden_cells(start.revealed)

    def on_hidden(search) -> tuple[int, int]:
        places = [(a, c) for a, c in search.actions(start) if isinstance(a, GraspPlace)]
        landed = sum(
            bool((search.grid.footprint_cells(search.shapes[a.obj], a.place) & hidden).any()) for a, _ in places
        )
        return landed, len(places)

    landed, placed = on_hidden(after)
    assert placed > 0 and landed == 0
    assert on_hidden(held)[0] > 0
    for action, child in after.actions(start):
        if isinstance(action, GraspPlace):
            assert child.revealed == start.revealed | after.reveal_bits(start.robot_pose, child.poses)
