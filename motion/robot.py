"""ARIO's arm in pinocchio: forward kinematics and inverse kinematics for horizontal grasps.

The arm is shoulder yaw, three pitch joints and a wrist roll. A horizontal gripper pointing
along the shoulder-yaw direction leaves a planar two-link problem for the shoulder and
elbow pitch, with the wrist pitch cancelling their sum; that closed form is exact, and the
tests check it against pinocchio's forward kinematics. pinocchio types stay in this module
and `motion.collision`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from tamp.errors import MotionError

GRIPPER_FRAME = "gripper_center_link"


@dataclass(frozen=True)
class ArmKinematics:
    """Link lengths and joint limits read from the URDF (base frame, metres and radians)."""

    shoulder_xyz_m: tuple[float, float, float]
    upper_arm_m: float
    forearm_m: float
    wrist_to_gripper_m: float
    lower_rad: tuple[float, ...]
    upper_rad: tuple[float, ...]

    def within_limits(self, q: np.ndarray) -> bool:
        return bool(np.all(q >= np.asarray(self.lower_rad) - 1e-9) and np.all(q <= np.asarray(self.upper_rad) + 1e-9))


class RobotModel:
    """The URDF as a pinocchio model (fixed base at base_link) with its collision geometry."""

    def __init__(self, urdf_path: str | Path, joint_names: tuple[str, ...]) -> None:
        text = Path(urdf_path).read_text()
        try:
            self.model = pin.buildModelFromXML(text)
            self.collision_model = pin.buildGeomFromUrdfString(self.model, text, pin.GeometryType.COLLISION)
        except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
            raise MotionError(f"{urdf_path}: cannot build the robot model: {exc}") from None
        names = tuple(self.model.names[1:])
        if names != tuple(joint_names):
            raise MotionError(f"{urdf_path}: arm joints are {names}, the robot file says {joint_names}")
        self.urdf_text = text
        self.data = self.model.createData()
        self.gripper_frame = self.model.getFrameId(GRIPPER_FRAME)
        self.kinematics = self._kinematics()

    @property
    def nq(self) -> int:
        return self.model.nq

    def forward(self, q: np.ndarray) -> np.ndarray:
        """T_base_gripper (4x4) of the gripper centre."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.gripper_frame].homogeneous.copy()

    def frame_pose(self, q: np.ndarray, frame: str) -> np.ndarray:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.model.getFrameId(frame)].homogeneous.copy()

    def _kinematics(self) -> ArmKinematics:
        q0 = np.zeros(self.nq)
        pin.framesForwardKinematics(self.model, self.data, q0)
        joint_xyz = [self.data.oMi[i].translation.copy() for i in range(1, self.model.njoints)]
        gripper = self.data.oMf[self.gripper_frame].translation.copy()
        return ArmKinematics(
            shoulder_xyz_m=tuple(float(v) for v in joint_xyz[0]),
            upper_arm_m=float(np.linalg.norm(joint_xyz[2] - joint_xyz[1])),
            forearm_m=float(np.linalg.norm(joint_xyz[3] - joint_xyz[2])),
            wrist_to_gripper_m=float(np.linalg.norm(gripper - joint_xyz[3])),
            lower_rad=tuple(float(v) for v in self.model.lowerPositionLimit),
            upper_rad=tuple(float(v) for v in self.model.upperPositionLimit),
        )


def horizontal_ik(kin: ArmKinematics, p_base: np.ndarray, roll_rad: float = 0.0) -> np.ndarray | None:
    """Joint angles putting the gripper centre at `p_base` (base frame), gripper horizontal and
    pointing away from the shoulder axis; the elbow-up solution, or None outside reach or limits."""
    sx, sy, sz = kin.shoulder_xyz_m
    dx, dy, dz = p_base[0] - sx, p_base[1] - sy, p_base[2] - sz
    q1 = math.atan2(dy, dx)
    # Wrist pitch joint: the gripper centre minus the horizontal wrist-to-gripper length.
    w = math.hypot(dx, dy) - kin.wrist_to_gripper_m
    h = dz
    l1, l2 = kin.upper_arm_m, kin.forearm_m
    c2 = (w * w + h * h - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if c2 > 1.0 + 1e-12 or c2 < -1.0 - 1e-12:
        return None
    c2 = max(-1.0, min(1.0, c2))
    best = None
    for a2 in (-math.acos(c2), math.acos(c2)):
        # Elevations measured up from the horizontal; a positive pitch joint turns the arm down.
        a1 = math.atan2(h, w) - math.atan2(l2 * math.sin(a2), l1 + l2 * math.cos(a2))
        q = np.array([q1, -a1, -a2, a1 + a2, roll_rad])
        if not kin.within_limits(q):
            continue
        elbow_z = l1 * math.sin(a1)
        if best is None or elbow_z > best[0]:
            best = (elbow_z, q)
    return None if best is None else best[1]


def grasp_height_m(object_height_m: float, fraction: float, max_m: float) -> float:
    """The grasp point's height above the shelf floor: a fraction of the object's, capped."""
    return min(object_height_m * fraction, max_m)


@dataclass(frozen=True, eq=False)
class HorizontalApproach:
    """A straight horizontal approach in the base frame, from a pre-grasp in front of the shelf
    to the grasp point, along the line from the shoulder-yaw axis (the only line a 5-DOF arm
    with a horizontal gripper can move the gripper centre along at a fixed height)."""

    pre_base: np.ndarray
    grasp_base: np.ndarray

    def points(self, step_m: float) -> list[np.ndarray]:
        n = max(1, int(math.ceil(float(np.linalg.norm(self.grasp_base - self.pre_base)) / step_m)))
        return [self.pre_base + (self.grasp_base - self.pre_base) * (k / n) for k in range(n + 1)]


def horizontal_approach(
    kin: ArmKinematics, T_base_world: np.ndarray, grasp_world: np.ndarray, front_x_world: float
) -> HorizontalApproach:
    """The approach to `grasp_world` whose pre-grasp lies where the line meets x = `front_x_world`
    (at least 5 cm out from the shoulder axis)."""
    p_grasp = (T_base_world @ np.append(grasp_world, 1.0))[:3]
    s = np.array(kin.shoulder_xyz_m[:2])
    u = (p_grasp[:2] - s) / np.linalg.norm(p_grasp[:2] - s)
    front = (T_base_world @ np.array([front_x_world, grasp_world[1], grasp_world[2], 1.0]))[:3]
    t_pre = max(0.05, float((front[:2] - s) @ u))
    return HorizontalApproach(np.array([s[0] + u[0] * t_pre, s[1] + u[1] * t_pre, p_grasp[2]]), p_grasp)
