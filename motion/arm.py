"""OMPL arm planning in the 5-D joint space, path simplification and time parametrisation.

OMPL objects live only inside `plan_joint_path` and plain lists come out, so nanobind never
reports leaked instances at exit. OMPL's camelCase stays in this module.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from tamp.errors import MotionError

PLANNERS = ("RRTConnect", "RRT", "KPIECE1", "BKPIECE1", "LBKPIECE1", "PRM")


@dataclass(frozen=True)
class JointLimits:
    """Per-joint position, speed and acceleration limits (radians)."""

    lower_rad: tuple[float, ...]
    upper_rad: tuple[float, ...]
    max_speed_rad_s: tuple[float, ...]
    max_accel_rad_s2: tuple[float, ...]


_OMPL_SEEDED = False


def seed_ompl_once(seed: int) -> None:
    """Seed OMPL's random generator, which is process-global and takes a seed only before its
    first use: later planners draw their seeds from it in creation order, so the same queries in
    the same order (the same scene, config and seed) give the same paths."""
    global _OMPL_SEEDED
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_WARN)
    if not _OMPL_SEEDED:
        ou.RNG.setSeed(int(seed) % (2**31 - 1) or 1)
        _OMPL_SEEDED = True


def trapezoid_time_s(distance: float, v_max: float, a_max: float) -> float:
    """Rest-to-rest time over `distance` with speed and acceleration limits."""
    d = abs(distance)
    if d == 0.0:
        return 0.0
    if d >= v_max * v_max / a_max:
        return d / v_max + v_max / a_max
    return 2.0 * math.sqrt(d / a_max)


def segment_time_s(q_a: np.ndarray, q_b: np.ndarray, limits: JointLimits) -> float:
    """Time of a synchronised rest-to-rest joint move: the slowest joint's trapezoid."""
    dq = np.abs(np.asarray(q_b) - np.asarray(q_a))
    return max(trapezoid_time_s(d, v, a) for d, v, a in zip(dq, limits.max_speed_rad_s, limits.max_accel_rad_s2))


def path_time_s(path: Sequence[np.ndarray], limits: JointLimits) -> float:
    """Stopping at each waypoint: never faster than one straight move from the first to the last."""
    return sum(segment_time_s(a, b, limits) for a, b in zip(path, path[1:]))


CHECKS_PER_S = 20000
"""State checks a planning second buys (the budget that replaces a wall-clock limit)."""


def solve_budgeted(setup, checks: list[int], timeout_s: float):
    """Run an OMPL SimpleSetup until its validity checker (counting into `checks[0]`) has used
    `timeout_s x CHECKS_PER_S` checks, or ten times `timeout_s` passed (a safety cap)."""
    from ompl import base as ob

    budget = int(timeout_s * CHECKS_PER_S)
    deadline = time.monotonic() + 10 * timeout_s
    return setup.solve(ob.PlannerTerminationCondition(lambda: checks[0] >= budget or time.monotonic() > deadline))


def plan_joint_path(
    in_collision: Callable[[np.ndarray], bool],
    q_start: np.ndarray,
    q_goal: np.ndarray,
    limits: JointLimits,
    seed: int,
    timeout_s: float = 1.0,
    planner: str = "RRTConnect",
    resolution_rad: float = 0.02,
    verify_rad: float | None = None,
) -> list[np.ndarray] | None:
    """A collision-free joint path from start to goal, simplified; None if none is found.
    OMPL checks motions every `resolution_rad`; the path returned is free at `verify_rad`
    (half that by default), the resolution an executive re-checks it at before sending it.

    Seeded and budgeted by state checks, not wall-clock time, so the same question and seed
    give the same path (or the same failure) on a loaded machine too. `timeout_s` is a safety
    cap only: at CHECKS_PER_S it buys `timeout_s x CHECKS_PER_S` checks, and planning stops at
    ten times `timeout_s` whatever the count.
    """
    from ompl import base as ob
    from ompl import geometric as og

    if planner not in PLANNERS:
        raise MotionError(f"unknown OMPL planner {planner!r}; one of {PLANNERS}")
    q_start, q_goal = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
    if in_collision(q_start) or in_collision(q_goal):
        return None
    n = len(q_start)
    verify_rad = resolution_rad / 2 if verify_rad is None else verify_rad
    # Straight segment first: most free-space moves need no sampling at all.
    if _segment_free(in_collision, q_start, q_goal, resolution_rad) and _segment_free(
        in_collision, q_start, q_goal, verify_rad
    ):
        return [q_start, q_goal]
    seed_ompl_once(seed)
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, limits.lower_rad[i])
        bounds.setHigh(i, limits.upper_rad[i])
    space.setBounds(bounds)
    space.setLongestValidSegmentFraction(resolution_rad / space.getMaximumExtent())
    setup = og.SimpleSetup(space)
    checks = [0]

    def valid(s) -> bool:
        checks[0] += 1
        return not in_collision(np.array([s[i] for i in range(n)]))

    setup.setStateValidityChecker(valid)
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i] = float(q_start[i])
        goal[i] = float(q_goal[i])
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(getattr(og, planner)(setup.getSpaceInformation()))
    solved = solve_budgeted(setup, checks, timeout_s)
    if not bool(solved) or not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution()
    path = setup.getSolutionPath()
    out = [np.array([path.getState(k)[i] for i in range(n)]) for k in range(path.getStateCount())]
    # OMPL checks motions at its own resolution; re-check at ours so nothing slips through.
    if not all(_segment_free(in_collision, a, b, verify_rad) for a, b in zip(out, out[1:])):
        return None
    return out


def _segment_free(
    in_collision: Callable[[np.ndarray], bool], q_a: np.ndarray, q_b: np.ndarray, step_rad: float
) -> bool:
    n = max(1, int(math.ceil(float(np.max(np.abs(q_b - q_a))) / step_rad)))
    return not any(in_collision(q_a + (q_b - q_a) * (k / n)) for k in range(n + 1))
