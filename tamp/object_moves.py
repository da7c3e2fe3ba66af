"""Where a held object can be put and how a large object can be pushed, from a robot pose: the
geometric part of the search's grasp-and-place and push-aside actions (3.4.2, 3.4.3), asked by the
object search, the grasp planner and `tamp.stuck` alike."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tamp.actions import MANIPULABLE, PushAside, ReachChecker
from tamp.corridor_reach import farthest_push_deg, mask_bits
from tamp.geometry import Pose2, Shape
from tamp.manipulation import ArmGeometry
from tamp.placement_grid import PlacementGrid
from tamp.world import Workspace, inside_workspace


class ObjectMoves:
    """Feasible placements and push-asides of one object among the others."""

    def __init__(
        self,
        workspace: Workspace,
        robot_poses: Sequence[Pose2],
        arm: ArmGeometry,
        grid: PlacementGrid,
        reach: ReachChecker,
    ) -> None:
        self.workspace, self.robot_poses, self.arm, self.grid, self.reach = workspace, robot_poses, arm, grid, reach

    def placements(
        self,
        robot_pose: int,
        shapes: Sequence[Shape],
        poses: Sequence[Pose2],
        j: int,
        rel_yaw_deg: float,
        hidden: np.ndarray,
    ) -> list[Pose2]:
        """Feasible placement poses of held object j from a robot pose, in grid order.

        Free of the other objects by the placement clearance, of the still-possible target
        poses' cells, inside the shelf, and reachable through a clear approach corridor.
        """
        shape = shapes[j]
        others = [(s, p) for k, (s, p) in enumerate(zip(shapes, poses)) if k != j]
        blocked = mask_bits(hidden)
        for s, p in others:
            blocked |= self.grid.footprint_bits(s, p)
        free = [pose for pose, cells in self.grid.sites(robot_pose, shape, rel_yaw_deg) if not cells & blocked]
        # the hand puts the object down as it grasped it, fingers in past its near side
        access = self.reach.access_all(robot_pose, shape, free, others, hidden, grasping=True)
        return [pose for pose, a in zip(free, access) if a == MANIPULABLE]

    def pushes(
        self, robot_pose: int, shapes: Sequence[Shape], poses: Sequence[Pose2], j: int, hidden: np.ndarray
    ) -> list[PushAside]:
        """Feasible push-asides of object j (3.4.3): inside the shelf all along the arc, and clear."""
        robot = self.robot_poses[robot_pose]
        shape = shapes[j]
        others = [(s, p) for k, (s, p) in enumerate(zip(shapes, poses)) if k != j]
        ws = self.workspace
        out = []
        for direction in (1, -1):
            angles = list(self.arm.push_angles_deg)
            farthest = farthest_push_deg(self.arm, ws, robot, shape, poses[j], direction)
            if farthest is not None and farthest not in angles:
                angles.append(farthest)
            for angle in angles:
                path = self.arm.push_path(robot, shape, poses[j], direction, angle)
                if all(inside_workspace(ws, shape, p) for p in path) and self.reach.push_clear(
                    robot_pose, shape, poses[j], direction, path, others, hidden
                ):
                    out.append(PushAside(j, direction, angle, path[-1]))
        return out
