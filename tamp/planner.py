"""Plan a scene end to end: search (4.2), then, where the target's true pose is known, the grasp (4.3).

This is where the robot file is unpacked into the plain values the planner's parts take.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tamp.actions import ActionTimer, FixedTimes, GraspPlace, MotionCheck, Move, Place, PushAside, ReachChecker
from tamp.baselines import greedy
from tamp.corridor_reach import CorridorReach
from tamp.errors import SceneError
from tamp.grasp_planner import GraspNode, GraspSearch
from tamp.manipulation import ArmGeometry
from tamp.plan import Plan, PlannedAction, PlanStep, expected_time_s
from tamp.problem import SearchProblem, build_problem
from tamp.robot_file import RobotSpec
from tamp.search import Edge, ExpandEvent, Limits, SearchResult, SearchStats, astar
from tamp.search_planner import Node, ObjectSearch, SearchOptions
from tamp.stuck import describe as describe_never
from tamp.stuck import revealable
from tamp.world import Scene

PLANNERS = ("proposed", "greedy", "astar")

CLEARING_TIME_SHARE = 0.25
"""Share of the planning limits (time and node budget) a grasp problem the model proves dead gets
to find what can be cleared of the target's way (its best partial path)."""

FALLBACK_SHARE = 0.5
"""Share of the planning limits (time and node budget) the weighted fallback search gets when
`PlanOptions.fallback_weight` is set; A* has the rest first."""


@dataclass(frozen=True)
class PlanOptions:
    """What `tamp plan` takes (spec/cli.md)."""

    planner: str = "proposed"
    times: str = "fixed"
    time_limit_s: float = 600.0
    max_actions: int = 20
    seed: int = 0
    placement_step_m: float = 0.03
    max_expansions: int | None = None
    """Node budget of each search (the object search, then the grasp search); None for none."""
    view_while_holding: bool = True
    """`SearchOptions.view_while_holding`: True, the thesis's grasp-and-place (a view while the
    object is held); False, the view after it is put down."""
    fallback_weight: float | None = None
    """None: the thesis's A* has the whole limit. A number w >= 1: A* has half of the time and node
    budget, and if it reaches its limit without a plan, weighted A* (f = g + w h) has the other
    half: a plan at most about w times the optimal expected time now, rather than none. Random
    draw 0 (66 cm cell, 7 objects) with a 20 s limit: A* alone has no plan; with w = 3 a plan
    2.1% dearer than A*'s optimum (which takes 97 s) in 10.5 s (`benchmarks/fallback.py`)."""

    def __post_init__(self) -> None:
        if self.planner not in PLANNERS:
            raise SceneError("plan options", "planner", f"must be one of {', '.join(PLANNERS)}, got {self.planner!r}")
        if self.times not in ("fixed", "motion"):
            raise SceneError("plan options", "times", f"must be fixed or motion, got {self.times!r}")
        check_limits("plan options", self.time_limit_s, self.max_actions, self.max_expansions)
        if not (math.isfinite(self.placement_step_m) and self.placement_step_m > 0):
            raise SceneError(
                "plan options", "placement_step_m", f"must be a positive length in metres, got {self.placement_step_m}"
            )
        w = self.fallback_weight
        if w is not None and not (isinstance(w, (int, float)) and math.isfinite(w) and w >= 1):
            raise SceneError("plan options", "fallback_weight", f"must be a finite number, at least 1, got {w}")


def check_limits(source: str, time_limit_s: float, max_actions: int, max_expansions: int | None) -> None:
    """SceneError naming `source` and the field unless the time limit is positive and finite and
    the action and node budgets are at least 1 (a request from the wire is checked the same way)."""
    if not (isinstance(time_limit_s, (int, float)) and math.isfinite(time_limit_s) and time_limit_s > 0):
        raise SceneError(source, "time_limit_s", f"must be a positive, finite number of seconds, got {time_limit_s}")
    for field, value in (("max_actions", max_actions), ("max_expansions", max_expansions)):
        if value is not None and not (isinstance(value, int) and value >= 1):
            raise SceneError(source, field, f"must be a whole number, at least 1, got {value}")


def share(limits: Limits, fraction: float) -> Limits:
    """The same limits with `fraction` of the time and of the node budget (at least one node)."""
    budget = None if limits.max_expansions is None else max(1, int(limits.max_expansions * fraction))
    return dataclasses.replace(limits, time_limit_s=limits.time_limit_s * fraction, max_expansions=budget)


def search_in_time(
    problem, limits: Limits, fallback_weight: float | None, on_expand: Callable[[ExpandEvent], None] | None = None
) -> SearchResult:
    """`astar` within `limits`; with `fallback_weight` (`PlanOptions.fallback_weight`), A* in
    part of them and, if it stops at a limit, weighted A* in the rest. The result's statistics
    are both searches' together; `weight` says which search answered."""
    if fallback_weight is None:
        return astar(problem, limits, on_expand)
    first = astar(problem, share(limits, 1 - FALLBACK_SHARE), on_expand)
    if first.success or first.limit not in ("time", "expansions"):
        return first
    second = astar(problem, share(limits, FALLBACK_SHARE), on_expand, weight=fallback_weight)
    a, b = first.stats, second.stats
    stats = SearchStats(
        a.expanded + b.expanded,
        a.generated + b.generated,
        a.refined + b.refined,
        a.dropped + b.dropped,
        a.planning_time_s + b.planning_time_s,
    )
    return dataclasses.replace(second, stats=stats, partial=second.partial or first.partial, weight=fallback_weight)


def fixed_times(robot: RobotSpec) -> FixedTimes:
    t = robot.planning.action_times_s
    return FixedTimes(t.move, t.grasp_place, t.push_aside, t.grasp_target, robot.gripper.spread_max_m)


def plan_scene(
    scene: Scene,
    options: PlanOptions = PlanOptions(),
    on_expand: Callable[[ExpandEvent], None] | None = None,
    timer: ActionTimer | None = None,
    reach: ReachChecker | None = None,
    problem: SearchProblem | None = None,
    check_ahead: MotionCheck | None = None,
) -> Plan:
    """Plan the search for the target and, if the scene gives its true pose, the grasp after it.
    `check_ahead` is asked of the search's actions before its first move (`ObjectSearch`)."""
    if options.planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}")
    problem, arm, timer, reach, search, limits = _setup(scene, options, timer, reach, problem, check_ahead)
    if options.planner == "greedy":
        result = greedy(search, np.random.default_rng(options.seed), limits)
    else:
        result = search_in_time(search, limits, options.fallback_weight, on_expand)
    names = [o.id for o in scene.objects]
    if search.never.bits:
        # No plan reveals all of HT; the search's plan for the rest is what an executive can do.
        reason = describe_never(search.never, search.n_ht, names)
        if not result.success:  # and the rest cannot be revealed either, or not within the limits
            reason += f"; of the others, {result.reason}"
        partial = result.edges if result.success else result.partial
        result = dataclasses.replace(result, edges=[], success=False, reason=reason, partial=partial)
    actions = _planned(result.edges, search, names, timer)
    partial = () if result.success else _planned(result.partial, search, names, timer)
    steps = _steps(
        result.edges if result.success else result.partial, search.start(), search.objects, search.hidden_boxes
    )
    stats = {
        "planning_time_s": result.stats.planning_time_s,
        "nodes_expanded": result.stats.expanded,
        "nodes_generated": result.stats.generated,
        "branching_factor": round(result.stats.branching_factor, 3),
        "max_expansions": options.max_expansions,
        "limit": result.limit,
        "heuristic_weight": result.weight if options.planner != "greedy" else None,
        "hidden_poses": problem.hidden.n,
        "hidden_poses_unobservable": problem.unobservable,
        "hidden_poses_never_revealed": search.never.bits.bit_count(),
        "stuck_objects": [names[k] for k in search.never.stuck],
        "motion_plans": timer.motion_plans,
    }
    found = grasp = None
    grasp_steps: tuple = ()
    if result.success and scene.target.pose is not None:
        found, grasp, grasp_steps = _found_and_grasp(
            scene, search, result.edges, actions, timer, reach, arm, limits, options
        )
    return Plan(
        scene=scene.name,
        planner=options.planner,
        times=options.times,
        seed=options.seed,
        success=result.success,
        reason=result.reason,
        expected_time_s=expected_time_s(actions) if result.success else None,
        actions=actions,
        found=found,
        grasp=grasp,
        stats=stats,
        steps=steps,
        grasp_steps=grasp_steps,
        partial=partial,
    )


def plan_grasp(
    scene: Scene,
    options: PlanOptions = PlanOptions(),
    timer: ActionTimer | None = None,
    reach: ReachChecker | None = None,
    problem: SearchProblem | None = None,
) -> Plan:
    """Only the grasp plan (4.3) from the scene as it stands: the target is in view at its pose.

    What the runtime plans once it has seen the target; no search for the rest of HT first.
    """
    if scene.target.pose is None:
        raise ValueError("plan_grasp needs the target's pose")
    problem, arm, timer, reach, search, limits = _setup(scene, options, timer, reach, problem)
    found, grasp, grasp_steps = _found_and_grasp(scene, search, [], (), timer, reach, arm, limits, options)
    return Plan(
        scene=scene.name,
        planner=options.planner,
        times=options.times,
        seed=options.seed,
        success=bool(grasp["success"]),
        reason=grasp["reason"],
        expected_time_s=None,
        actions=(),
        found=found,
        grasp=grasp,
        stats={
            "hidden_poses": problem.hidden.n,
            "motion_plans": timer.motion_plans,
            "max_expansions": options.max_expansions,
        },
        grasp_steps=grasp_steps,
    )


def _setup(
    scene: Scene,
    options: PlanOptions,
    timer: ActionTimer | None,
    reach: ReachChecker | None,
    problem: SearchProblem | None,
    check_ahead: MotionCheck | None = None,
):
    """The pieces both planners start from; the defaults are the thesis's times and the corridor."""
    problem = problem or build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    timer = timer or fixed_times(scene.robot)
    reach = reach or CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    search = ObjectSearch(
        problem,
        timer,
        reach,
        arm,
        SearchOptions(
            sampling=options.planner != "astar",
            placement_step_m=options.placement_step_m,
            view_while_holding=options.view_while_holding,
        ),
        check_ahead,
    )
    limits = Limits(
        time_limit_s=options.time_limit_s, max_depth=options.max_actions, max_expansions=options.max_expansions
    )
    return problem, arm, timer, reach, search, limits


def _steps(edges: list[Edge], node, objects_of, hidden_of=lambda node: ()) -> tuple[PlanStep, ...]:
    """What an executive needs of each action (`PlanStep`)."""
    out = []
    for e in edges:
        out.append(PlanStep(node.robot_pose, e.action, tuple(objects_of(node.poses)), hidden_of(node)))
        node = e.child
    return tuple(out)


def _planned(
    edges: list[Edge], search: ObjectSearch, names: list[str], timer: ActionTimer
) -> tuple[PlannedAction, ...]:
    out = []
    node = search.start()
    total = 0.0
    n = search.n_ht
    for e in edges:
        total += e.time_s
        a = _describe(e.action, node.robot_pose, node.poses, names, e.time_s, e.revealed / n if n else 0.0, total)
        motions = timer.motions(node.robot_pose, e.action, tuple(search.objects(node.poses)), search.hidden_boxes(node))
        out.append(dataclasses.replace(a, motions=motions) if motions else a)
        node = e.child
    return tuple(out)


def _describe(
    action, robot_pose: int, poses, names: list[str], time_s: float, revealed: float, cumulative: float
) -> PlannedAction:
    if isinstance(action, Move):
        return PlannedAction("move", action.to_pose, time_s, revealed, cumulative)
    if isinstance(action, (GraspPlace, Place)):
        return PlannedAction(
            action.kind,
            robot_pose,
            time_s,
            revealed,
            cumulative,
            names[action.obj],
            tuple(poses[action.obj].as_list()),
            tuple(action.place.as_list()),
        )
    if isinstance(action, PushAside):
        return PlannedAction(
            "push_aside",
            robot_pose,
            time_s,
            revealed,
            cumulative,
            names[action.obj],
            tuple(poses[action.obj].as_list()),
            tuple(action.to.as_list()),
            "ccw" if action.direction > 0 else "cw",
        )
    return PlannedAction("grasp_target", robot_pose, time_s, revealed, cumulative, "target")


def target_index(problem: SearchProblem) -> int | None:
    """The HT index of the target's true pose (symmetry folded), or None when it is not hidden."""
    t = problem.scene.target
    ht = problem.hidden
    period = t.shape.symmetry_deg
    yaw = 0.0 if period == 0 else t.pose.yaw_deg % period
    match = np.nonzero(
        (np.abs(ht.xy_m[:, 0] - t.pose.x_m) < 1e-6)
        & (np.abs(ht.xy_m[:, 1] - t.pose.y_m) < 1e-6)
        & (np.abs(ht.yaw_deg - yaw) < 1e-6)
    )[0]
    return int(match[0]) if len(match) else None


@dataclass(frozen=True)
class StuckTruth:
    """What no plan changes in a scene whose target's true pose is known (`tamp.stuck`)."""

    stuck: tuple[int, ...]
    """Objects no robot pose can grasp or push, in scene order: they stay where they stand."""
    target_hidden: bool | None
    """Whether only they hide the target's true pose, or no view sees it even with the shelf empty:
    then no plan reveals it. None when the start view already sees it. Poses given up among pushes
    only (`NeverRevealed.pushed_only`) are not counted: another sequence of pushes may reveal them."""


def stuck_truth(scene: Scene) -> StuckTruth:
    """The objects of `scene` nothing moves, and whether they alone keep its target hidden: a draw
    whose target they hide admits no solution with this robot."""
    if scene.target.pose is None:
        raise SceneError(scene.name, "target.pose", "is needed to know what hides the target")
    _, _, _, _, search, _ = _setup(scene, PlanOptions(), None, None, None)
    stuck = search.never.stuck
    idx = target_index(search.problem)
    if idx is None:
        return StuckTruth(stuck, None)
    start = tuple(o.pose for o in scene.objects)
    return StuckTruth(stuck, not revealable(search, start, stuck) >> idx & 1)


def solvable_knowing_target(
    scene: Scene, max_expansions: int = 20000, reach: ReachChecker | None = None
) -> bool | None:
    """Whether some plan of the model's actions reveals and grasps the target of `scene` when it is
    told where the target stands (only its true pose possible), by exhaustive A* within
    `max_expansions` nodes per search; None where that proves nothing. False is a proof that no
    plan reaches the target without that knowledge either (more possible poses only block more
    approaches and placements): no sequence reveals it, only stuck objects hide it
    (`stuck_truth`), or it is in view at the start and no grasp plan reaches it. A grasp that
    fails after the search's plan proves nothing (another revealing plan may leave the shelf
    graspable), nor does a pose given up among pushes, nor a budget's end. The proof holds for
    the `reach` model (default the corridor); an executive that also plans with another (coal's
    exact reach) asks of it too."""
    if scene.target.pose is None:
        raise SceneError(scene.name, "target.pose", "is needed to plan as if the target were known")
    problem = build_problem(scene)
    idx = target_index(problem)
    only = np.zeros(problem.hidden.n, dtype=bool)
    if idx is not None:  # None: the start view sees the target, so only its grasp is planned
        only[idx] = True
    problem = dataclasses.replace(problem, hidden=problem.hidden.subset(only))
    plan = plan_scene(scene, PlanOptions(planner="astar", max_expansions=max_expansions), reach=reach, problem=problem)
    if not plan.success:
        if plan.stats["limit"] is not None:
            return None
        if plan.stats["hidden_poses_never_revealed"]:
            return False if stuck_truth(scene).target_hidden else None
        return False
    if plan.grasp["success"]:
        return True
    return False if not plan.actions and plan.grasp["limit"] is None else None


def _found_and_grasp(scene, search: ObjectSearch, edges, actions, timer, reach, arm, limits, options: PlanOptions):
    idx = target_index(search.problem)
    node: Node = search.start()
    after, held, parent = 0, -1, node
    if idx is not None:
        for k, e in enumerate(edges, start=1):
            if e.child.revealed >> idx & 1:
                after, parent = k, node
                held = e.action.obj if isinstance(e.action, GraspPlace) else -1
                node = e.child
                break
            node = e.child
    found_time = actions[after - 1].cumulative_time_s if after else 0.0
    found = {"after_action": after, "time_s": round(found_time, 6)}
    poses = (parent.poses if held >= 0 else node.poses) + (scene.target.pose,)
    # Grasp planning places on the search's grid: a coarser one wastes the room a packed shelf
    # has, and the five bottles of h could then not all be put aside.
    gs = GraspSearch(search, scene.target.shape, timer, reach, arm, options.planner != "astar").with_start(
        GraspNode(node.robot_pose, poses, held)
    )
    if gs.graspable_somewhere(scene.target.pose):
        result = search_in_time(gs, limits, options.fallback_weight)
        if not result.success and not result.partial and result.reason.startswith("no action sequence"):
            # The model proves no grasp (an object in the way is stuck): clear all else from the
            # target's way, so an executive acts, looks again and plans with what it then sees.
            clearing = astar(gs.clearing(), share(limits, CLEARING_TIME_SHARE))
            result = dataclasses.replace(result, partial=clearing.edges)
    else:
        result = SearchResult(
            [], False, "the target cannot be grasped from any robot pose, even with the shelf cleared"
        )
    names = [o.id for o in scene.objects] + ["target"]
    g_actions = []
    gnode = gs.start()
    total = 0.0
    for e in result.edges:
        total += e.time_s
        a = _describe(e.action, gnode.robot_pose, gnode.poses, names, e.time_s, 0.0, total)
        motions = timer.motions(gnode.robot_pose, e.action, tuple(gs.objects(gnode.poses)))
        g_actions.append(dataclasses.replace(a, motions=motions).to_dict())
        gnode = e.child
    for a in g_actions:
        a.pop("revealed", None)
    grasp = {
        "success": result.success,
        "reason": result.reason,
        "limit": result.limit,
        "heuristic_weight": result.weight,
        "time_s": round(total, 6),
        "total_time_s": round(found_time + total, 6),
        "actions": g_actions,
    }
    if result.success or not result.partial:
        return found, grasp, _steps(result.edges, gs.start(), gs.objects)
    # No grasp plan within the limits: the search's path that clears the most of the target's
    # way (its steps are the plan's grasp steps), for an executive to act and plan again.
    partial, gnode, total = [], gs.start(), 0.0
    for e in result.partial:
        total += e.time_s
        partial.append(_describe(e.action, gnode.robot_pose, gnode.poses, names, e.time_s, 0.0, total).to_dict())
        gnode = e.child
    for a in partial:
        a.pop("revealed", None)
    grasp["best_partial"] = partial
    return found, grasp, _steps(result.partial, gs.start(), gs.objects)
