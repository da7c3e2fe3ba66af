"""The runtime's planning call: the search or the grasp plan from one view, with the space seen
empty and the actions execution found infeasible left out, and the fallbacks it makes on its own.

A pure function of its inputs (`plan_view`), so the executive (`bridge.runtime`), the plan
workers (`bridge.planner_service`) and `tamp replan` (`bridge.replan`) make the same plan from
the same view, byte for byte.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motion.reach import CoalReach
from motion.timing import FeasibleFixedTimes, MotionTimes
from tamp.actions import GraspPlace, GraspTarget, Move, Place, PushAside
from tamp.plan import Plan
from tamp.planner import PlanOptions, check_limits, fixed_times, plan_grasp, plan_scene
from tamp.problem import SearchProblem, build_problem
from tamp.world import RobotPoses, Scene, Workspace


@dataclass(frozen=True)
class RuntimeOptions:
    """How the runtime plans and checks."""

    planner: str = "proposed"
    times: str = "fixed"
    """Action times for the search while running: fixed (fast) or motion; execution always uses motion plans."""
    time_limit_s: float = 60.0
    """Per planning call, s."""
    max_expansions: int | None = None
    """Node budget per search of a planning call; None for the time limit alone."""
    max_actions: int = 20
    max_steps: int = 30
    """Actions executed before the run gives up."""
    seed: int = 0
    prior_margin_m: float = 0.08
    """The workspace prior: the scene file's cell grown by this, m."""
    base_tolerance_m: float = 0.005
    """A relocalised base further than this from its candidate pose is corrected, m."""
    base_tolerance_deg: float = 0.3
    max_correction_m: float = 0.05
    """A relocalisation further than this from odometry is taken for a wrong match and ignored, m."""
    max_correction_deg: float = 5.0
    check_tolerance_m: float = 0.02
    """An object observed further than this from its predicted pose counts as a deviation, m."""
    driver_wait_s: float = 10.0
    """How long to wait for a lost driver before giving up, s."""
    plan_clearance_m: float = 0.003
    """Clearance the planning call's motion checks keep beyond execution's, m: between the view a
    plan is made from and the one its step is executed from, perception moves objects and the
    base by millimetres, and a motion planned to the millimetre is then refused."""
    grasp_feasible: bool = True
    """With fixed times, the grasp plan's edges are motion-checked as they are expanded (lazily), so
    it holds no action the arm cannot make; the search's are not (it re-plans after every view)."""
    reach: str = "corridor"
    """Accessibility in the search: "corridor" (geometric, fast) or "coal" (IK and coal collision
    of every approach: slower, and it admits grasps the corridor's straight sweep refuses)."""
    planner_via: str = "local"
    """Where plans are made: "local" (in this process) or "zenoh" (any `tamp plan-worker` on tamp/plan)."""

    def __post_init__(self) -> None:
        check_limits("runtime options", self.time_limit_s, self.max_actions, self.max_expansions)


class ExcludingTimes:
    """An ActionTimer that removes the actions execution found infeasible, lazily (a removed
    edge is an infeasible motion, not an error) and otherwise defers to the planner's timer."""

    lazy = True

    def __init__(self, inner, banned: set) -> None:
        self.inner, self.banned = inner, banned
        # Moves are banned where a view saw the objects as they stand, and whole grasps where no
        # placement (or no grasp at all) was possible: perception re-estimates the objects by
        # millimetres from view to view, so these match worlds within REVISIT_TOLERANCE_M.
        self.tolerant: dict = {}
        for r, key, world in banned:
            if key[0] in ("move", "grasp", "grasp alone"):
                self.tolerant.setdefault((r, key), []).append(world)

    def time_s(self, robot_pose, action, objects=(), hidden=()):
        world = rounded_world(objects)
        if (robot_pose, ban_key(action), world) in self.banned:
            return None
        if isinstance(action, Move) and self._near(robot_pose, ban_key(action), world):
            return None
        if isinstance(action, GraspPlace) and self._near(robot_pose, ("grasp", action.obj), world):
            return None  # the object cannot be grasped from here, wherever it would go
        alone = alone_key(action, objects)
        if alone is not None and self._near(robot_pose, alone[0], rounded_world(alone[1])):
            return None  # nor, standing where it stands, whatever else is around it
        return self.inner.time_s(robot_pose, action, objects, hidden)

    def _near(self, robot_pose: int, key: tuple, world: tuple) -> bool:
        return any(same_world(world, seen) for seen in self.tolerant.get((robot_pose, key), ()))

    def __getattr__(self, name):
        return getattr(self.inner, name)


REVISIT_TOLERANCE_M = 0.02
"""How far apart two estimates of the same objects may be and still be the same arrangement, m
(as the runtime's check of a prediction)."""


def same_world(world: tuple, other: tuple) -> bool:
    return len(world) == len(other) and all(
        abs(a - b) <= REVISIT_TOLERANCE_M + 1e-9 for p, q in zip(world, other) for a, b in zip(p, q)
    )


def ban_key(action):
    # Banned by what the action does, not by its exact poses, which perception re-estimates.
    if isinstance(action, PushAside):
        return ("push", action.obj, action.direction, round(action.angle_deg))
    if isinstance(action, (GraspPlace, Place)):
        return (action.kind, action.obj, round(action.place.x_m, 2), round(action.place.y_m, 2))
    if isinstance(action, Move):
        return (action.kind, action.to_pose)
    return (action.kind,)


def alone_key(action, objects):
    """The grasp of an action as a question about its object alone: (ban key, objects), or None."""
    if isinstance(action, GraspPlace):
        return ("grasp alone", action.obj), (objects[action.obj],)
    if isinstance(action, GraspTarget):
        return ("grasp alone", "target"), (objects[-1],)
    return None


def rounded_world(objects) -> tuple:
    # The world an action was found infeasible in, to the centimetre: perception re-estimates
    # poses by millimetres between views, and a different arrangement may make it feasible.
    return tuple((round(p.x_m, 2), round(p.y_m, 2)) for _, p in objects)


def plan_view(
    scene: Scene,
    poses: RobotPoses,
    seen: np.ndarray,
    grasping: bool,
    banned: set,
    options: RuntimeOptions,
    workspace: Workspace,
    on_expand: Callable | None = None,
) -> tuple[SearchProblem, Plan]:
    """The runtime's planning call from one view: the search (or, with the target in view, the
    grasp planner alone) from candidate `poses.start`, without the space seen empty and the
    actions found infeasible. A pure function of its inputs: `tamp replan` calls it too.
    With the corridor model, a call that leaves nothing to act on is made again with coal's
    exact approach: the corridor's straight sweep refuses grasps the arm can make (f trials 3
    and 8 in the closed-loop benchmark: the only objects left to move were "blocked")."""
    problem, plan = _plan_view(scene, poses, seen, grasping, banned, options, workspace, on_expand)
    if options.reach == "corridor" and not actionable(plan, grasping):
        problem, plan = _plan_view(
            scene, poses, seen, grasping, banned, dataclasses.replace(options, reach="coal"), workspace, on_expand
        )
        plan = dataclasses.replace(plan, stats={**plan.stats, "reach": "coal"})
    return problem, plan


def actionable(plan: Plan, grasping: bool) -> bool:
    """Whether the runtime has something to do with a plan: a complete one, or a partial path."""
    if grasping:
        return plan.grasp is not None and (
            plan.grasp["success"] or bool(plan.grasp.get("best_partial") and plan.grasp_steps)
        )
    return plan.success or bool(plan.partial)


def _plan_view(
    scene: Scene,
    poses: RobotPoses,
    seen: np.ndarray,
    grasping: bool,
    banned: set,
    options: RuntimeOptions,
    workspace: Workspace,
    on_expand: Callable | None,
) -> tuple[SearchProblem, Plan]:
    problem = build_problem(scene, poses, seen)
    if options.times == "motion":
        inner = MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed, options.plan_clearance_m)
    else:
        inner = fixed_times(scene.robot)
    timer = ExcludingTimes(inner, banned)
    reach = CoalReach.from_spec(scene.robot, poses.poses, workspace) if options.reach == "coal" else None
    po = PlanOptions(
        options.planner,
        options.times,
        options.time_limit_s,
        options.max_actions,
        options.seed,
        max_expansions=options.max_expansions,
    )
    if grasping:
        if options.times == "fixed" and options.grasp_feasible:
            # Motion-checked first, in half the time; if that runs out, the geometric grasp plan
            # (execution bans what the arm cannot make and plans again). A motion-checked search
            # that ends without a plan is the answer (the geometric one would only hold steps
            # the arm cannot make), once it is made without the planning margin too: what
            # clears by less than the margin is better than nothing (d trial 7 of the closed-loop benchmark).
            half = dataclasses.replace(
                po,
                time_limit_s=po.time_limit_s / 2,
                max_expansions=None if po.max_expansions is None else max(1, po.max_expansions // 2),
            )
            for extra_m in dict.fromkeys((options.plan_clearance_m, 0.0)):
                feasible = ExcludingTimes(
                    FeasibleFixedTimes(
                        inner, MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed, extra_m)
                    ),
                    banned,
                )
                plan = plan_grasp(scene, half, timer=feasible, reach=reach, problem=problem)
                if plan.grasp is None or plan.grasp["success"] or plan.grasp.get("limit") is not None:
                    break
            if plan.grasp is None or plan.grasp["success"] or plan.grasp.get("limit") is None:
                return problem, plan
            po = half
        return problem, plan_grasp(scene, po, timer=timer, reach=reach, problem=problem)
    return problem, plan_scene(scene, po, timer=timer, reach=reach, problem=problem, on_expand=on_expand)


def banned_to_json(banned: set) -> list:
    return sorted((json.loads(json.dumps(b)) for b in banned), key=json.dumps)


def banned_from_json(items: list) -> set:
    def tup(x):
        return tuple(tup(v) for v in x) if isinstance(x, list) else x

    return {tup(b) for b in items}
