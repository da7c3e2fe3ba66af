"""The search planners on tiny scenes with known optima, and plan-level properties on shipped scenes."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from tamp.actions import MANIPULABLE, GraspPlace, Move
from tamp.corridor_reach import CorridorReach
from tamp.errors import SceneError
from tamp.footprint_distance import footprint_distance
from tamp.manipulation import ArmGeometry
from tamp.planner import PlanOptions, fixed_times, plan_scene
from tamp.problem import build_problem
from tamp.search import Limits, astar
from tamp.search_planner import ObjectSearch, SearchOptions
from tamp.world import load_scene, scene_from_dict
from tests.conftest import BUDGET, ROOT, SAFETY_S


def _tiny_scene(scene_paths, keep: tuple[int, ...]):
    """Scene b with only some of its bottles: small enough to enumerate, and a move alone is not enough."""
    base = load_scene(scene_paths["b"])
    return dataclasses.replace(base, name="tiny", objects=tuple(base.objects[i] for i in keep))


def _search(scene, sampling: bool, step: float):
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    reach = CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    return ObjectSearch(
        problem, fixed_times(scene.robot), reach, arm, SearchOptions(sampling=sampling, placement_step_m=step)
    )


def _brute_force(search: ObjectSearch, depth: int) -> float:
    """The least expected time over every action sequence of at most `depth` actions."""
    best = np.inf

    def dfs(node, g, t, d):
        nonlocal best
        if search.is_goal(node):
            best = min(best, g)
            return
        if d == depth or g >= best:
            return
        for edge in search.successors(node, g, t):
            dfs(edge.child, g + edge.cost, t + edge.time_s, d + 1)

    dfs(search.start(), 0.0, 0.0, 0)
    return best


@pytest.mark.slow
@pytest.mark.parametrize("keep", [(0, 1), (1, 2)])
def test_exhaustive_astar_equals_brute_force_and_proposed_is_never_better(scene_paths, keep):
    scene = _tiny_scene(scene_paths, keep)
    exhaustive = _search(scene, sampling=False, step=0.07)
    result = astar(exhaustive, Limits(max_depth=4))
    assert result.success
    optimum = _brute_force(_search(scene, sampling=False, step=0.07), depth=4)
    g = sum(e.cost for e in result.edges)
    assert g == pytest.approx(optimum, rel=1e-9)
    assert len(result.edges) >= 2 and any(not isinstance(e.action, Move) for e in result.edges)
    proposed = astar(_search(scene, sampling=True, step=0.07), Limits(max_depth=4))
    assert proposed.success
    assert sum(e.cost for e in proposed.edges) >= optimum - 1e-9


@pytest.mark.parametrize("keep", [(0, 1), (1, 2)])
def test_heuristic_is_admissible_along_the_optimal_plan(scene_paths, keep):
    scene = _tiny_scene(scene_paths, keep)
    search = _search(scene, sampling=False, step=0.07)
    result = astar(search, Limits(max_depth=4))
    node, g, elapsed = search.start(), 0.0, 0.0
    for k, edge in enumerate(result.edges):
        # The optimal plan's own cost from here on is what no admissible bound may exceed.
        assert search.heuristic(node, g, elapsed) <= sum(e.cost for e in result.edges[k:]) + 1e-9
        node, g, elapsed = edge.child, g + edge.cost, elapsed + edge.time_s
    assert search.heuristic(node, g, elapsed) == 0.0


def _replay(scene, plan_dict):
    """Check a plan step by step: no overlaps, manipulated objects accessible, every pose revealed."""
    problem = build_problem(scene)
    # Without sampling: every feasible action, so whatever the sampled plan took must be there.
    search = _search(scene, sampling=False, step=PlanOptions().placement_step_m)
    node = search.start()
    names = [o.id for o in scene.objects]
    revealed = 0
    for a in plan_dict["search"]["actions"]:
        match = None
        for action, child in search.actions(node):
            if a["type"] == "move" and isinstance(action, Move) and action.to_pose == a["robot_pose"]:
                match = child
            elif (
                a["type"] in ("grasp_place", "push_aside")
                and not isinstance(action, Move)
                and names[action.obj] == a["object"]
            ):
                to = action.place if isinstance(action, GraspPlace) else action.to
                if np.allclose(to.as_list(), a["to"]):
                    grasping = isinstance(action, GraspPlace)  # the fingers in past a large object's near side
                    assert (
                        search.access(node.robot_pose, node.poses, action.obj, node.revealed, grasping) == MANIPULABLE
                    )
                    match = child
        assert match is not None, f"action {a} is not feasible where it stands"
        assert match.revealed.bit_count() - node.revealed.bit_count() == round(a["revealed"] * problem.hidden.n)
        node = match
        objs = search.objects(node.poses)
        for i in range(len(objs)):
            for k in range(i + 1, len(objs)):
                assert footprint_distance(*objs[i], *objs[k]) > 0
        revealed = node.revealed
    assert revealed == search.all_bits


@pytest.mark.parametrize("name", ["a", "b", "c"])
def test_plans_on_shipped_scenes_replay_and_sum_up(scene_paths, name):
    scene = load_scene(scene_paths[name])
    plan = plan_scene(scene, PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET))
    assert plan.success, plan.reason
    d = plan.to_dict()
    acts = d["search"]["actions"]
    assert sum(a["revealed"] for a in acts) == pytest.approx(1.0, abs=len(acts) * 5e-7)  # each rounded to 6 decimals
    assert d["search"]["expected_time_s"] == pytest.approx(
        sum(a["revealed"] * a["cumulative_time_s"] for a in acts), abs=1e-3
    )  # fractions are rounded to 6 decimals
    assert all(
        b["cumulative_time_s"] == pytest.approx(a["cumulative_time_s"] + b["time_s"]) for a, b in zip(acts, acts[1:])
    )
    _replay(scene, d)
    # The target's true pose is revealed by the action the plan says.
    assert 1 <= d["found"]["after_action"] <= len(acts)


def test_greedy_plan_is_valid_and_not_better_than_proposed(scene_paths):
    scene = load_scene(scene_paths["a"])
    proposed = plan_scene(scene, PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET))
    greedy = plan_scene(scene, PlanOptions(planner="greedy"))
    if greedy.success:
        _replay(scene, greedy.to_dict())
        assert greedy.expected_time_s >= proposed.expected_time_s - 1e-6


@pytest.mark.slow
def test_same_seed_same_json_bytes(tmp_path):
    outs = []
    for k in range(2):
        path = tmp_path / f"plan{k}.json"
        res = subprocess.run(
            [
                sys.executable,
                "-m",
                "tamp.cli",
                "plan",
                "configs/scenes/b.yaml",
                "--json",
                str(path),
                "--no-timing",
                "--seed",
                "3",
                "--max-expansions",
                str(BUDGET),
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert res.returncode == 0, res.stderr
        # nothing but the command's own words: no report of OMPL objects left alive at exit
        assert res.stderr == ""
        outs.append(path.read_bytes())
    assert outs[0] == outs[1]
    d = json.loads(outs[0])
    assert d["format"] == "tamp-plan/1" and d["seed"] == 3 and "planning_time_s" not in d["stats"]


def test_plan_json_to_stdout_and_exit_codes(tmp_path):
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "plan",
            "configs/scenes/a.yaml",
            "--json",
            "-",
            "--times",
            "fixed",
            "--max-expansions",
            str(BUDGET),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0
    assert json.loads(res.stdout)["success"] is True
    res = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "plan", "configs/scenes/a.yaml", "--times", "fixed", "--max-actions", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 1 and "no plan" in res.stdout
    res = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "plan", "configs/scenes/a.yaml", "--planner", "magic"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "--planner" in res.stderr
    for option, value in (
        ("--max-expansions", "0"),
        ("--time-limit", "-5"),
        ("--time-limit", "nan"),
        ("--max-actions", "0"),
    ):
        res = subprocess.run(
            [sys.executable, "-m", "tamp.cli", "plan", "configs/scenes/a.yaml", option, value],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert res.returncode == 2 and option in res.stderr and "Traceback" not in res.stderr, (
            option,
            value,
            res.stderr,
        )


def test_a_plan_beyond_the_limits_reports_its_most_revealing_part(scene_paths):
    from tamp.planner import PlanOptions, fixed_times, plan_scene
    from tamp.problem import build_problem
    from tamp.search_planner import ObjectSearch
    from tamp.world import load_scene

    scene = load_scene(scene_paths["a"])
    plan = plan_scene(
        scene, PlanOptions("proposed", "fixed", SAFETY_S, 1, 0, max_expansions=BUDGET)
    )  # one action cannot reveal all of HT
    assert not plan.success and "at most 1 actions" in plan.reason and plan.actions == ()
    assert len(plan.partial) == 1 and len(plan.steps) == 1
    # By brute force: the best single action from the start is the one revealing the most.
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    search = ObjectSearch(
        problem, fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses), arm
    )
    best = max(e.child.revealed.bit_count() for e in search.successors(search.start(), 0.0, 0.0))
    assert plan.partial_revealed * problem.hidden.n == pytest.approx(best)
    data = json.loads(plan.to_json())
    assert data["search"]["actions"] == [] and data["search"]["best_partial"]["revealed"] == pytest.approx(
        best / problem.hidden.n, abs=1e-6
    )


def test_a_grasp_beyond_the_limits_reports_the_path_clearing_most_of_the_way(scene_paths):
    from tamp.grasp_planner import GraspNode, GraspSearch
    from tamp.planner import PlanOptions, fixed_times, plan_grasp
    from tamp.problem import build_problem
    from tamp.search_planner import ObjectSearch, SearchOptions
    from tamp.world import load_scene

    # h: five bottles before the target; three actions cannot clear the way and grasp.
    scene = load_scene(scene_paths["h"])
    plan = plan_grasp(scene, PlanOptions("proposed", "fixed", SAFETY_S, 3, 0, max_expansions=BUDGET))
    assert not plan.grasp["success"] and "at most 3 actions" in plan.grasp["reason"]
    assert len(plan.grasp["best_partial"]) == len(plan.grasp_steps) > 0 and plan.grasp["actions"] == []
    # By brute force over every path of at most three actions: the partial path ends where the
    # fewest objects stand in the target's way.
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    timer, reach = fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    gs = GraspSearch(
        ObjectSearch(problem, timer, reach, arm, SearchOptions(placement_step_m=PlanOptions().placement_step_m)),
        scene.target.shape,
        timer,
        reach,
        arm,
    )
    gs.with_start(GraspNode(problem.robot_poses.start, tuple(o.pose for o in scene.objects) + (scene.target.pose,)))
    frontier, best = [gs.start()], gs.progress(gs.start())
    for _ in range(3):
        frontier = [e.child for n in frontier for e in gs.successors(n, 0.0, 0.0)]
        best = max([best] + [gs.progress(n) for n in frontier])
    node = gs.start()
    for action in (s.action for s in plan.grasp_steps):
        node = next(e.child for e in gs.successors(node, 0.0, 0.0) if e.action == action)
    assert gs.progress(node) == best > gs.progress(gs.start())


@pytest.mark.slow
def test_the_grasp_heuristic_counts_what_stands_in_the_way_of_the_way_and_stays_admissible(scene_paths):
    from tamp.grasp_planner import GraspNode, GraspSearch

    # h's target behind bottle_2 and bottle_4, and bottle_4 behind bottle_1 (and bottle_2) from
    # every robot pose: three objects to move before the grasp, not two.
    data = yaml.safe_load(scene_paths["h"].read_text())
    data["objects"] = [o for o in data["objects"] if o["id"] in ("bottle_1", "bottle_2", "bottle_4")]
    scene = scene_from_dict(data, scene_paths["h"])
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    timer, reach = fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    start = GraspNode(1, tuple(o.pose for o in scene.objects) + (scene.target.pose,))

    def grasp_search(heuristic: bool) -> GraspSearch:
        # Placements every 6 cm, not 3: the same three objects in the way, on a graph small
        # enough for Dijkstra to search exhaustively in seconds.
        gs = GraspSearch(
            ObjectSearch(problem, timer, reach, arm, SearchOptions(placement_step_m=0.06)),
            scene.target.shape,
            timer,
            reach,
            arm,
        )
        if not heuristic:
            gs.heuristic = lambda node, g, elapsed_s: 0.0  # Dijkstra: the optimum of the same graph
        return gs.with_start(start)

    gs = grasp_search(True)
    assert gs.heuristic(start, 0.0, 0.0) == pytest.approx(3 * timer.grasp_place_s + timer.grasp_target_s)
    optimum = astar(grasp_search(False), Limits(SAFETY_S, 8, max_expansions=2 * BUDGET))
    assert optimum.success
    result = astar(gs, Limits(SAFETY_S, 8, max_expansions=2 * BUDGET))
    cost = sum(e.cost for e in optimum.edges)
    assert result.success and sum(e.cost for e in result.edges) == pytest.approx(cost)
    # Every node of the optimal path: the heuristic is at most the cost still to go.
    node, to_go = start, cost
    for e in optimum.edges:
        assert gs.heuristic(node, 0.0, 0.0) <= to_go + 1e-9
        node, to_go = e.child, to_go - e.cost


def test_a_grasp_the_model_proves_impossible_clears_all_else_from_the_target_s_way(scene_paths):
    from tamp.grasp_planner import GraspNode, GraspSearch
    from tamp.planner import plan_grasp

    # a, and a stick 1.5 x 1.2 cm right in front of the target: narrower than the gripper holds
    # (2 cm) across any approach and too small to push, it can be moved from nowhere, so no grasp
    # exists in this model.
    # (In a run such a sliver is mostly an object seen in part.) The plan's partial path clears all
    # else from the target's way, for an executive to act and look again.
    data = yaml.safe_load(scene_paths["a"].read_text())
    data["objects"].append(
        {"id": "card", "shape": {"type": "box", "size": [0.015, 0.012, 0.15]}, "pose": [0.85, -0.03, 0.0]}
    )
    scene = scene_from_dict(data, scene_paths["a"])
    plan = plan_grasp(scene, PlanOptions("proposed", "fixed", SAFETY_S, 20, 0, max_expansions=BUDGET))
    assert not plan.grasp["success"] and plan.grasp["reason"].startswith("no action sequence")
    partial = plan.grasp["best_partial"]
    assert partial and {a["object"] for a in partial} <= {"bottle_1", "bottle_2", "bottle_3"}
    # Followed, it leaves only the card in the way from some robot pose, at the least cost: the
    # same as a uniform-cost search (heuristic 0) over the same problem finds.
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    timer, reach = fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    search = ObjectSearch(problem, timer, reach, arm, SearchOptions(placement_step_m=PlanOptions().placement_step_m))
    start = GraspNode(problem.robot_poses.start, tuple(o.pose for o in scene.objects) + (scene.target.pose,))
    clearing = GraspSearch(search, scene.target.shape, timer, reach, arm, clear_only=True).with_start(start)
    node = clearing.start()
    for action in (s.action for s in plan.grasp_steps):
        node = next(e.child for e in clearing.successors(node, 0.0, 0.0) if e.action == action)
    card = len(scene.objects) - 1
    assert clearing.is_goal(node)
    assert any(clearing._blocking(r, node.poses) == [card] for r in range(clearing.n_poses))

    class UniformCost(GraspSearch):
        def heuristic(self, node, g, elapsed_s):
            return 0.0

    best = astar(
        UniformCost(search, scene.target.shape, timer, reach, arm, clear_only=True).with_start(start),
        Limits(SAFETY_S, max_expansions=BUDGET),
    )
    assert best.success
    assert partial[-1]["cumulative_time_s"] == pytest.approx(sum(e.time_s for e in best.edges))


@pytest.mark.parametrize(
    "field,value",
    [
        ("time_limit_s", -5.0),
        ("time_limit_s", float("nan")),
        ("time_limit_s", float("inf")),
        ("max_actions", 0),
        ("max_expansions", 0),
        ("planner", "dijkstra"),
        ("times", "wall"),
        ("placement_step_m", 0.0),
        ("fallback_weight", 0.5),
        ("fallback_weight", float("nan")),
    ],
)
def test_plan_options_refuse_limits_no_search_can_keep(field, value):
    with pytest.raises(SceneError, match=f"plan options: {field}: must"):
        PlanOptions(**{field: value})


def test_the_search_checks_its_actions_before_the_first_move_and_drops_those_refused(scene_paths):
    scene = load_scene(scene_paths["d"])
    options = PlanOptions(max_expansions=BUDGET, time_limit_s=SAFETY_S)
    free = plan_scene(scene, options)
    first = free.actions[0]
    assert first.type == "grasp_place"  # d's best plan starts with a grasp where the robot stands
    refused = [o.id for o in scene.objects].index(first.object)
    asked: list[int] = []

    def check(robot_pose, action, objects, hidden) -> bool:
        asked.append(robot_pose)
        return not (isinstance(action, GraspPlace) and action.obj == refused)

    checked = plan_scene(scene, options, check_ahead=check)
    assert checked.success and checked.expected_time_s >= free.expected_time_s
    ahead = []
    for a in checked.actions:
        if a.type == "move":
            break
        ahead.append(a)
    assert all(a.object != first.object for a in ahead)
    # Only what the plan does before it moves is asked: every question is at the start's pose.
    assert asked and set(asked) == {first.robot_pose}
