"""Where the base stands in the world frame the start view set: each view after a base move is
registered (kiss-icp's voxel map and ICP, `perception.relocalize`) against the start view's
static structure and the previous view's objects, and a base off its candidate pose by more
than a tolerance is driven back to it.

The start view's boards and room anchor every relocalisation, so base errors do not chain from
view to view; the previous view's objects tell the shelf's repeated boards apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from perception.relocalize import Relocalizer, ViewCoverage
from tamp.errors import PerceptionError
from tamp.geometry import Pose2
from tamp.visibility import T_world_base
from tamp.world import Workspace


@dataclass(frozen=True)
class Fix:
    """One relocalisation: the base's pose in the world, or None with the reason it was not taken."""

    pose: Pose2 | None
    note: str = ""


def offset(pose: Pose2, candidate: Pose2) -> tuple[float, float]:
    """How far a pose is from a candidate: (m, deg)."""
    return (
        math.hypot(pose.x_m - candidate.x_m, pose.y_m - candidate.y_m),
        abs((pose.yaw_deg - candidate.yaw_deg + 180) % 360 - 180),
    )


@dataclass(frozen=True)
class Correction:
    """A base driven back to its candidate: the goal to command, in odometry's frame, and where
    the base stands once it is there."""

    goal_odom: Pose2
    """Odometry's reading at the goal (what base commands are given in)."""
    located: Pose2
    """Where it stands in the world: the candidate, up to the correction's own error, which the
    next relocalisation measures (when that one fails, this is the best estimate; the view's
    pose before the correction was off by the whole of it)."""


def correction(candidate: Pose2, odometry: Pose2, found: Pose2) -> Correction:
    """The correction of a base found at `found` (world) while odometry says `odometry`: the
    relocalised error, driven out."""
    goal = Pose2(
        candidate.x_m + odometry.x_m - found.x_m,
        candidate.y_m + odometry.y_m - found.y_m,
        candidate.yaw_deg + odometry.yaw_deg - found.yaw_deg,
    )
    return Correction(goal, candidate)


class Localiser:
    """Relocalises views against the start view's map."""

    def __init__(
        self,
        workspace: Workspace,
        start_points_world: np.ndarray,
        max_correction_m: float,
        max_correction_deg: float,
        relocalizer: Relocalizer | None = None,
        coverage: ViewCoverage | None = None,
    ) -> None:
        self.workspace = workspace
        self.max_correction_m, self.max_correction_deg = max_correction_m, max_correction_deg
        self.relocalizer = relocalizer or Relocalizer()
        self.coverage = coverage
        """What the start view could see (`ViewCoverage`): a view is registered on that part of it
        and judged by the share of it on the map; None uses all of the view for both."""
        self.static_map = start_points_world[~self.in_cell(start_points_world)]
        """The start view's static structure, in the world frame it defines."""

    def in_cell(self, points_world: np.ndarray) -> np.ndarray:
        """Which points lie inside the cell (objects), as opposed to its boards and the room."""
        lo = np.asarray(self.workspace.min_m) + [0.0, 0.015, 0.006]
        hi = np.asarray(self.workspace.max_m) - 0.015
        return np.all((points_world > lo) & (points_world < hi), axis=1)

    def locate(self, previous_world: np.ndarray, points_world: np.ndarray, placed_at: Pose2) -> Fix:
        """Where the base stood for a view whose points were placed from `placed_at`; a failed or
        implausible registration (further from odometry than the limits) is not taken."""
        # The scan in the base frame: undo the pose the points were placed with.
        T_bw = np.linalg.inv(T_world_base(placed_at))
        scan_base = points_world @ T_bw[:3, :3].T + T_bw[:3, 3]
        map_world = np.vstack([self.static_map, previous_world[self.in_cell(previous_world)]])
        try:
            r = self.relocalizer.relocalize(map_world, scan_base, placed_at, coverage=self.coverage)
        except PerceptionError as exc:
            return Fix(None, f"relocalisation failed ({exc}); keeping odometry")
        if r.correction_m > self.max_correction_m or r.correction_deg > self.max_correction_deg:
            return Fix(
                None,
                f"relocalisation {r.correction_m * 1000:.0f} mm / {r.correction_deg:.1f} deg from odometry is "
                "implausible; keeping odometry",
            )
        return Fix(r.pose)
