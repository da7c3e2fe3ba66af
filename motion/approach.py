"""Where the gripper meets an object from a robot pose, as IK of the ARIO arm: the pre-grasp
and grasp of the horizontal approach (thesis 3.4), the sides a push starts from, the held
object in the gripper frame and how far the fingers open.

The answers are kept per geometric question as read-only arrays: every lower bound of the
search asks them of the objects as they stand, and most nodes share most of their objects' poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from motion.collision import pre_shaped_gap_m
from motion.robot import RobotModel, grasp_height_m, horizontal_approach, horizontal_ik
from tamp.actions import Action, GraspTarget, PushAside
from tamp.cache import BoundedCache
from tamp.geometry import Pose2, Shape
from tamp.manipulation import ArmGeometry, back_board_shift_m
from tamp.visibility import T_world_base
from tamp.world import Workspace

Objects = tuple[tuple[Shape, Pose2], ...]


class Approaches:
    """The approach geometry of one robot's candidate poses in one cell."""

    def __init__(
        self,
        robot: RobotModel,
        robot_poses: Sequence[Pose2],
        workspace: Workspace,
        hand: ArmGeometry | None,
        grasp_height_fraction: float,
        max_grasp_height_m: float,
        approach_offset_m: float,
        clearance_m: float,
    ) -> None:
        self.robot = robot
        self.robot_poses = tuple(robot_poses)
        self.workspace = workspace
        self.hand = hand
        self.grasp_height_fraction = grasp_height_fraction
        self.max_grasp_height_m = max_grasp_height_m
        self.approach_offset_m = approach_offset_m
        self.clearance_m = clearance_m
        self._approach_cache = BoundedCache(65536)
        self._push_side_cache = BoundedCache(65536)

    def push_side(self, robot_pose: int, shape: Shape, pose: Pose2, direction: int):
        """Pre-push and contact configurations: on the object's arc, just behind it in the push
        direction (read-only arrays, kept per question)."""
        key = (robot_pose, shape, pose, direction)
        hit = self._push_side_cache.get(key, _UNSET)
        if hit is _UNSET:
            hit = self._push_side_cache.put(key, _read_only(self._push_side_of(robot_pose, shape, pose, direction)))
        return hit

    def _push_side_of(self, robot_pose: int, shape: Shape, pose: Pose2, direction: int):
        T_world = T_world_base(self.robot_poses[robot_pose])
        T_base_world = np.linalg.inv(T_world)
        sx, sy, _ = self.robot.kinematics.shoulder_xyz_m
        # The same contact as the planner's push model; here in the base frame.
        cx, cy, gap = self.hand.push_contact(self.robot_poses[robot_pose], shape, pose, direction)
        c = (T_base_world @ np.array([cx, cy, 0.0, 1.0]))[:2]
        rho = math.hypot(c[0] - sx, c[1] - sy)
        alpha = math.atan2(c[1] - sy, c[0] - sx)
        z = self.workspace.min_m[2] + self.push_height(shape)
        contact = np.array([sx + rho * math.cos(alpha), sy + rho * math.sin(alpha), z])
        front = (T_base_world @ np.array([self.workspace.min_m[0] - self.approach_offset_m, 0.0, 0.0, 1.0]))[0]
        t_pre = max(0.05, (front - sx) / max(1e-6, math.cos(alpha)))
        pre = np.array([sx + t_pre * math.cos(alpha), sy + t_pre * math.sin(alpha), z])
        roll = math.pi / 2 if self.hand.push_upright else 0.0
        q_pre, q_contact = (
            horizontal_ik(self.robot.kinematics, pre, roll),
            horizontal_ik(self.robot.kinematics, contact, roll),
        )
        return None if q_pre is None or q_contact is None else (q_pre, q_contact, gap)

    def grasp_height(self, shape: Shape) -> float:
        return grasp_height_m(shape.height_m, self.grasp_height_fraction, self.max_grasp_height_m)

    def push_height(self, shape: Shape) -> float:
        """Where the hand pushes, above the shelf floor: at the grasp height, and with the hand
        upright (its palm's width standing) high enough for the palm to clear the floor."""
        z = self.grasp_height(shape)
        return max(z, self.hand.palm_width_m / 2 + 2 * self.clearance_m) if self.hand.push_upright else z

    def approach(
        self, robot_pose: int, shape: Shape, pose: Pose2, lift_m: float = 0.0, shift_m: float | None = None
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        """IK of the pre-grasp (in front of the shelf on the approach line) and the grasp, `lift_m`
        up (read-only arrays, kept per question). `shift_m`: the gripper centre this far short of
        the object's centre (a placement: where the grasp that picked it holds it), not the grasp's
        own shift for `pose`."""
        key = (robot_pose, shape, pose, lift_m, shift_m)
        hit = self._approach_cache.get(key)
        if hit is None:
            hit = self._approach_cache.put(key, _read_only(self._approach_of(robot_pose, shape, pose, lift_m, shift_m)))
        return hit

    def _approach_of(
        self, robot_pose: int, shape: Shape, pose: Pose2, lift_m: float, shift_m: float | None
    ) -> tuple[np.ndarray | None, np.ndarray | None]:
        T_base_world = np.linalg.inv(T_world_base(self.robot_poses[robot_pose]))
        z = self.workspace.min_m[2] + self.grasp_height(shape) + lift_m
        grasp = np.array([pose.x_m, pose.y_m, z])
        u, shift = self.grasp_shift(robot_pose, shape, pose)
        grasp[:2] -= u * (shift if shift_m is None else shift_m)
        a = horizontal_approach(
            self.robot.kinematics, T_base_world, grasp, self.workspace.min_m[0] - self.approach_offset_m
        )
        return horizontal_ik(self.robot.kinematics, a.pre_base), horizontal_ik(self.robot.kinematics, a.grasp_base)

    def grasp_shift(self, robot_pose: int, shape: Shape, pose: Pose2) -> tuple[np.ndarray, float]:
        """The approach direction (world x-y) and how far the gripper centre stops short of the
        object's centre along it (`ArmGeometry.grasp_shift_m`: the palm stops at a deep object's
        near face, the fingertips inside any object's far side), and near the back board so the
        fingertips keep the clearance from it. The fingers still close around the object."""
        T_world = T_world_base(self.robot_poses[robot_pose])
        s = (T_world @ np.array([*self.robot.kinematics.shoulder_xyz_m[:2], 0.0, 1.0]))[:2]
        u = (np.array([pose.x_m, pose.y_m]) - s) / np.linalg.norm(np.array([pose.x_m, pose.y_m]) - s)
        rel = pose.yaw_deg - math.degrees(math.atan2(u[1], u[0]))
        shift = self.hand.grasp_shift_m(shape, rel)
        return u, max(
            shift,
            back_board_shift_m(
                pose.x_m, float(u[0]), self.workspace.max_m[0], self.clearance_m, self.hand.fingertip_reach_m
            ),
        )

    def grasp_holds(self, robot_pose: int, shape: Shape, pose: Pose2) -> bool:
        """Whether a grasp of the object standing at `pose` closes on it: the fingers, stopped short
        for the back board, stay HOLD_DEPTH_M inside its near face (`ArmGeometry.holds_before_back`)."""
        return self.hand.holds_before_back(
            self.robot_poses[robot_pose], shape, pose, self.workspace.max_m[0], self.clearance_m
        )

    def held(
        self, shape: Shape, pose: Pose2, robot_pose: int, shift_m: float | None = None
    ) -> tuple[Shape, np.ndarray]:
        """The held object in the gripper frame: its centre ahead of the gripper centre by the
        grasp's shift (`shift_m`: that of the grasp that picked it, for a placement), at its yaw
        relative to the approach (`ArmGeometry.grasp`: the fingers do not turn it)."""
        rel = pose.yaw_rad - self.approach_yaw_rad(robot_pose, pose)
        T = np.eye(4)
        T[:2, :2] = [[math.cos(rel), -math.sin(rel)], [math.sin(rel), math.cos(rel)]]
        T[0, 3] = self.grasp_shift(robot_pose, shape, pose)[1] if shift_m is None else shift_m
        T[2, 3] = shape.height_m / 2 - self.grasp_height(shape)
        return shape, T

    def finger_gap_m(self, robot_pose: int, action: Action, objects: Objects) -> float | None:
        """The fingers open to the grasped object's width across them plus the clearance each side
        (as the planner's approach corridor assumes; the runtime opens them so far, no farther);
        None for a push, which is made with the gripper closed."""
        if isinstance(action, PushAside):
            return None
        shape, pose = objects[len(objects) - 1 if isinstance(action, GraspTarget) else action.obj]
        return pre_shaped_gap_m(
            shape, pose.yaw_deg, math.degrees(self.approach_yaw_rad(robot_pose, pose)), self.clearance_m
        )

    def approach_yaw_rad(self, robot_pose: int, pose: Pose2) -> float:
        robot = self.robot_poses[robot_pose]
        sx, sy, _ = self.robot.kinematics.shoulder_xyz_m
        c, s = math.cos(robot.yaw_rad), math.sin(robot.yaw_rad)
        return math.atan2(pose.y_m - (robot.y_m + s * sx + c * sy), pose.x_m - (robot.x_m + c * sx - s * sy))


_UNSET = object()
"""A cache's "not computed yet" (None is an answer: no IK)."""


def _read_only(arrays):
    """The arrays of a cached answer made read-only, so no caller can change what others get."""
    if arrays is None:
        return None
    for a in arrays:
        if isinstance(a, np.ndarray):
            a.setflags(write=False)
    return arrays
