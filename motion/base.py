"""OMPL base planning in SE(2) for the differential drive, footprint against the shelf, and durations.

A differential drive turns in place, drives straight, and turns again; the planner's SE(2)
path is executed that way segment by segment, and its duration follows from the speed and
acceleration limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motion.arm import seed_ompl_once, solve_budgeted, trapezoid_time_s
from tamp.geometry import Pose2
from tamp.world import Workspace


@dataclass(frozen=True)
class BaseLimits:
    max_speed_m_s: float
    max_accel_m_s2: float
    max_turn_rad_s: float
    max_turn_accel_rad_s2: float
    footprint_radius_m: float


def base_free(x: float, y: float, workspace: Workspace, radius_m: float, shelf_half_width_m: float = 0.6) -> bool:
    """The circular footprint stays in front of the shelf unit (x < x_min), whose front spans
    the workspace's width plus the side boards and more (`shelf_half_width_m` about its centre)."""
    cy = (workspace.min_m[1] + workspace.max_m[1]) / 2
    if abs(y - cy) > shelf_half_width_m + radius_m:
        return True
    return x + radius_m < workspace.min_m[0]


def turn_drive_turn_s(a: Pose2, b: Pose2, limits: BaseLimits) -> float:
    """Duration of turning to face b, driving to it and turning to b's yaw."""
    dx, dy = b.x_m - a.x_m, b.y_m - a.y_m
    dist = math.hypot(dx, dy)
    if dist < 1e-6:
        return trapezoid_time_s(_wrap(b.yaw_rad - a.yaw_rad), limits.max_turn_rad_s, limits.max_turn_accel_rad_s2)
    heading = math.atan2(dy, dx)
    # Driving backwards is allowed: pick the heading that turns less overall.
    best = math.inf
    for h in (heading, heading + math.pi):
        t = (
            trapezoid_time_s(_wrap(h - a.yaw_rad), limits.max_turn_rad_s, limits.max_turn_accel_rad_s2)
            + trapezoid_time_s(dist, limits.max_speed_m_s, limits.max_accel_m_s2)
            + trapezoid_time_s(_wrap(b.yaw_rad - h), limits.max_turn_rad_s, limits.max_turn_accel_rad_s2)
        )
        best = min(best, t)
    return best


def lower_bound_s(a: Pose2, b: Pose2, limits: BaseLimits) -> float:
    """Never above the executed time: straight-line distance or the net turn, at top speed."""
    return max(
        trapezoid_time_s(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m), limits.max_speed_m_s, limits.max_accel_m_s2),
        trapezoid_time_s(_wrap(b.yaw_rad - a.yaw_rad), limits.max_turn_rad_s, limits.max_turn_accel_rad_s2),
    )


def plan_base_path(
    a: Pose2, b: Pose2, workspace: Workspace, limits: BaseLimits, seed: int, timeout_s: float = 1.0
) -> list[Pose2] | None:
    """An SE(2) path from a to b whose footprint stays clear of the shelf (OMPL RRTConnect)."""
    from ompl import base as ob
    from ompl import geometric as og

    def valid_xy(x: float, y: float) -> bool:
        return base_free(x, y, workspace, limits.footprint_radius_m)

    if not (valid_xy(a.x_m, a.y_m) and valid_xy(b.x_m, b.y_m)):
        return None
    if _straight_free(a, b, valid_xy):
        return [a, b]
    seed_ompl_once(seed)
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    lo = np.minimum([a.x_m, a.y_m], [b.x_m, b.y_m]) - 1.5
    hi = np.maximum([a.x_m, a.y_m], [b.x_m, b.y_m]) + 1.5
    for i in range(2):
        bounds.setLow(i, float(lo[i]))
        bounds.setHigh(i, float(hi[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    checks = [0]

    def valid(s) -> bool:
        checks[0] += 1
        return valid_xy(s.getX(), s.getY())

    setup.setStateValidityChecker(valid)
    start, goal = space.allocState(), space.allocState()
    start.setXY(a.x_m, a.y_m)
    start.setYaw(a.yaw_rad)
    goal.setXY(b.x_m, b.y_m)
    goal.setYaw(b.yaw_rad)
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    if not bool(solve_budgeted(setup, checks, timeout_s)) or not setup.haveExactSolutionPath():
        return None
    setup.simplifySolution()
    path = setup.getSolutionPath()
    return [
        Pose2(path.getState(k).getX(), path.getState(k).getY(), math.degrees(path.getState(k).getYaw()))
        for k in range(path.getStateCount())
    ]


def path_duration_s(path: list[Pose2], limits: BaseLimits) -> float:
    return sum(turn_drive_turn_s(a, b, limits) for a, b in zip(path, path[1:]))


def straight_path_free(a: Pose2, b: Pose2, workspace: Workspace, limits: BaseLimits) -> bool:
    """Whether the base drives from a to b in a straight line (what `plan_base_path` then returns)."""

    def valid_xy(x: float, y: float) -> bool:
        return base_free(x, y, workspace, limits.footprint_radius_m)

    return valid_xy(a.x_m, a.y_m) and valid_xy(b.x_m, b.y_m) and _straight_free(a, b, valid_xy)


def _straight_free(a: Pose2, b: Pose2, valid_xy) -> bool:
    n = max(1, int(math.ceil(math.hypot(b.x_m - a.x_m, b.y_m - a.y_m) / 0.01)))
    return all(valid_xy(a.x_m + (b.x_m - a.x_m) * k / n, a.y_m + (b.y_m - a.y_m) * k / n) for k in range(n + 1))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi
