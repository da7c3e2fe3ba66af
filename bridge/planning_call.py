"""The runtime's planning call: the search or the grasp plan from one view, with the space seen
empty and the actions execution found infeasible left out, and the fallbacks it makes on its own.

A pure function of its inputs (`plan_view`), so the executive (`bridge.runtime`), the plan
workers (`bridge.planner_service`) and `tamp replan` (`bridge.replan`) make the same plan from
the same view, byte for byte.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bridge.failure_memory import Ban, ExcludingTimes
from motion.feasible_times import FeasibleFixedTimes, WithoutRefused
from motion.reach import CoalReach
from motion.timing import MotionTimes
from tamp.actions import Move
from tamp.errors import NoPlanFound
from tamp.heap import settled_heap
from tamp.plan import Plan, PlanStep
from tamp.planner import PlanOptions, fixed_times, plan_grasp, plan_scene
from tamp.problem import SearchProblem, build_problem
from tamp.world import RobotPoses, Scene, Workspace

_PLAN_FIELDS = frozenset(f.name for f in dataclasses.fields(PlanOptions))

FALLBACK_WEIGHT = 3.0
"""The runtime's `PlanOptions.fallback_weight`: on random draw 0's 7-object cell weighted A* with 3
plans in under a second, 2.1% dearer than A*'s optimum, which takes 97 s (`benchmarks/fallback.py`)."""


@dataclass(frozen=True)
class RuntimeOptions:
    """How the runtime plans and checks."""

    plan: PlanOptions = PlanOptions(
        times="fixed", time_limit_s=60.0, fallback_weight=FALLBACK_WEIGHT, view_while_holding=False
    )
    """The search of every planning call: planner, action times while running (fixed: fast;
    execution always uses motion plans), time limit (s) and node budget per call, seed, and the
    weighted search that answers when A* reaches half the limit (`PlanOptions.fallback_weight`):
    a robot that waits for the optimal plan loses more time than the plan saves. A grasp-and-place
    reveals what the view after it sees (`PlanOptions.view_while_holding` False): the executor
    looks once the object is put down, so a plan that counted on a view while holding placed
    objects where no view had looked (random draw 20: a held prism lowered onto the hidden target)."""
    max_steps: int = 30
    """Actions executed before the run gives up."""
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
    it holds no action the arm cannot make."""
    search_feasible: bool = True
    """With fixed times, the search's arm actions before its first base move (what the runtime
    does before it plans again from the next view) are motion-checked as they are expanded, and
    dropped where the arm cannot make them. Without it they are checked once planned, and every
    refusal costs a planning call: on a random 66 cm cell with 7 objects, six of the seven calls
    before the robot first moved planned an arm action it could not make there
    (`benchmarks/closed_loop.py --suite random`, draw 0)."""
    reach: str = "corridor"
    """Accessibility in the search: "corridor" (geometric, fast) or "coal" (IK and coal collision
    of every approach: slower, and it admits grasps the corridor's straight sweep refuses)."""
    planner_via: str = "local"
    """Where plans are made: "local" (in this process) or "zenoh" (any `tamp plan-worker` on tamp/plan)."""

    @property
    def seed(self) -> int:
        return self.plan.seed

    def replace(self, **changes) -> RuntimeOptions:
        """These options with some fields changed, those of `PlanOptions` among them (None keeps a field)."""
        changes = {k: v for k, v in changes.items() if v is not None}
        plan = {k: v for k, v in changes.items() if k in _PLAN_FIELDS}
        rest = {k: v for k, v in changes.items() if k not in _PLAN_FIELDS}
        return dataclasses.replace(self, plan=dataclasses.replace(self.plan, **plan), **rest)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RuntimeOptions:
        """The inverse of `to_dict`; also reads the flat form (the plan's fields beside the others)."""
        d = dict(d)
        plan = d.pop("plan", {})
        return cls().replace(**plan, **d)


def plan_view(
    scene: Scene,
    poses: RobotPoses,
    seen: np.ndarray,
    grasping: bool,
    banned: frozenset[Ban],
    options: RuntimeOptions,
    workspace: Workspace,
    on_expand: Callable | None = None,
) -> tuple[SearchProblem, Plan]:
    """The runtime's planning call from one view: the search (or, with the target in view, the
    grasp planner alone) from candidate `poses.start`, without the space seen empty and the
    actions found infeasible. A pure function of its inputs: `tamp replan` calls it too.
    With the corridor model, a call that leaves nothing to act on is made again with coal's
    exact approach: the corridor's straight sweep refuses grasps the arm can make (f trials 3
    and 8 in the closed-loop benchmark: the only objects left to move were "blocked").
    The run's history stays out of the search's garbage collections (`tamp.heap`)."""
    with settled_heap():
        problem, plan = plan_once(scene, poses, seen, grasping, banned, options, workspace, on_expand)
        if options.reach == "corridor" and not actionable(plan, grasping):
            problem, plan = plan_once(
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


@dataclass(frozen=True)
class Followed:
    """The plan the runtime follows from one view, and how it came to it."""

    plan: Plan
    calls: int
    """Planning calls made."""
    note: str | None = None
    """Why an earlier plan is followed up to its infeasible action, if it is."""


def plan_ahead(
    plan_call: Callable[[], Plan],
    infeasible_at: Callable[[tuple[PlanStep, ...]], int | None],
    grasping: bool,
    tries: int,
) -> Followed:
    """The plan to follow: planned again, up to `tries` times, while a later arm action of it has
    no motion plan (`infeasible_at` bans that action and gives its index). Where the plans made
    without such actions leave nothing to do, the first one is followed up to its infeasible
    action: the robot acts and plans again from the view that leaves it, rather than stop while a
    first step it can make is known."""
    plan, calls, prefix = plan_call(), 1, None
    field = "grasp_steps" if grasping else "steps"
    for _ in range(tries):
        steps = getattr(plan, field)
        at = infeasible_at(steps)
        if at is None:
            break
        prefix = prefix or dataclasses.replace(plan, **{field: steps[:at]})
        try:
            plan = plan_call()
        except NoPlanFound as exc:
            plan = dataclasses.replace(plan, success=False, reason=str(exc), steps=(), partial=(), grasp_steps=())
        calls += 1
    if prefix is not None and not getattr(plan, field):
        n = len(getattr(prefix, field))
        return Followed(
            prefix, calls, f"the plans without it leave nothing to do ({plan.reason}); following the first {n} actions"
        )
    return Followed(plan, calls)


CHECKED_PLANS = 6
"""Grasp plans `plan_grasp_checked` makes at most, each without the steps the checks of the ones
before it found infeasible."""


def plan_grasp_checked(
    plan_with: Callable[[object, PlanOptions], Plan], timer, motion: MotionTimes, options: PlanOptions
) -> Plan:
    """A grasp plan made with `timer` (fixed times: no motion planned in the search), checked step by
    step with `motion` once made, and made again without the step found infeasible, up to
    CHECKED_PLANS plans within the options' time limit (lazy checking of the path alone, as in
    LazyPRM): the motion layer is asked of a few plans' steps, not of every edge a search expands.
    Where the last still has a step the arm cannot make, the steps before it are the plan (a
    partial one), for the runtime to act and plan again from what it then sees. Without it, each
    step the arm cannot make costs the runtime a planning call of its own."""
    start = time.perf_counter()
    without = WithoutRefused(timer, motion)
    plan, made, at = None, 0, None
    while made < CHECKED_PLANS:
        left_s = None if options.time_limit_s is None else options.time_limit_s - (time.perf_counter() - start)
        if plan is not None and left_s is not None and left_s <= 0:
            break
        again = plan_with(without, options if left_s is None else dataclasses.replace(options, time_limit_s=left_s))
        made += 1
        if plan is not None and not again.grasp_steps:
            break  # without the refused steps nothing is left
        plan = again
        at = next(
            (
                k
                for k, s in enumerate(plan.grasp_steps)
                if not isinstance(s.action, Move)
                and motion.evaluate(s.robot_pose, s.action, s.objects, s.hidden) is None
            ),
            None,
        )
        if at is None:
            break
    if at:  # a first step without a motion is left to the runtime, which bans it and plans again
        plan = _up_to(plan, at)
    return dataclasses.replace(plan, stats={**plan.stats, "checked_plans": made})


def _up_to(plan: Plan, k: int) -> Plan:
    """A grasp plan cut before its step k, as a partial plan."""
    done = plan.grasp["actions"] if plan.grasp["success"] else plan.grasp.get("best_partial", [])
    what = " ".join(str(done[k][f]) for f in ("type", "object") if f in done[k])
    reason = f"the arm has no motion for step {k + 1} of the grasp plan ({what})"
    grasp = {**plan.grasp, "success": False, "reason": reason, "best_partial": done[:k]}
    return dataclasses.replace(plan, success=False, reason=reason, grasp=grasp, grasp_steps=plan.grasp_steps[:k])


def plan_once(
    scene: Scene,
    poses: RobotPoses,
    seen: np.ndarray,
    grasping: bool,
    banned: frozenset[Ban],
    options: RuntimeOptions,
    workspace: Workspace,
    on_expand: Callable | None = None,
) -> tuple[SearchProblem, Plan]:
    """`plan_view` with the options' reach model alone (no second call with coal's)."""
    problem = build_problem(scene, poses, seen)
    po = options.plan
    if po.times == "motion":
        inner = MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed, options.plan_clearance_m)
    else:
        inner = fixed_times(scene.robot)
    timer = ExcludingTimes(inner, banned)
    reach = CoalReach.from_spec(scene.robot, poses.poses, workspace) if options.reach == "coal" else None
    if grasping:
        if po.times == "fixed" and options.grasp_feasible:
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
                motion = MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed, extra_m)
                feasible = ExcludingTimes(FeasibleFixedTimes(inner, motion), banned)
                plan = plan_grasp(scene, half, timer=feasible, reach=reach, problem=problem)
                if plan.grasp is None or plan.grasp["success"] or plan.grasp.get("limit") is not None:
                    break
            if plan.grasp is None or plan.grasp["success"] or plan.grasp.get("limit") is None:
                return problem, plan
            # Checked as execution checks, without the planning margin: a plan the arm can make is
            # not refused for clearing by less (scene g's draw 0: its one step, the grasp of the
            # target, refused with the margin, made way for four actions, the last of which failed).
            exact = (
                motion if extra_m == 0.0 else MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed)
            )
            return problem, plan_grasp_checked(
                lambda t, po: plan_grasp(scene, po, timer=t, reach=reach, problem=problem), timer, exact, half
            )
        return problem, plan_grasp(scene, po, timer=timer, reach=reach, problem=problem)
    check = None
    if po.times == "fixed" and options.search_feasible:
        motion = MotionTimes.from_spec(scene.robot, poses.poses, workspace, options.seed, options.plan_clearance_m)

        def check(robot_pose, action, objects, hidden) -> bool:
            return motion.evaluate(robot_pose, action, objects, hidden) is not None

    return problem, plan_scene(
        scene, po, timer=timer, reach=reach, problem=problem, on_expand=on_expand, check_ahead=check
    )
