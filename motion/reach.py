"""A coal-backed `ReachChecker` (thesis 4.2.4): out of reach = no IK solution for the horizontal
grasp; blocked = the horizontal approach (pre-grasp to grasp, fingers pre-shaped) collides
with a board or another object, or crosses a still-possible target pose. The approach ends
where the motion layer's grasp does (`Approaches.grasp_shift`: short of a deep object's centre
and of the back board), so a grasp the arm can make is not refused here.

The approach of each (robot pose, object, pose) is sampled once: the world poses of the
arm's collision geometries along it are cached, and each obstacle is then checked against
them with coal after a bounding-box test. Possible target poses are a voxel set, so they are
checked on the floor grid with the geometric corridor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from motion.approach import Approaches
from motion.collision import ARM_LINKS, board_boxes, coal_shape, object_transform, pre_shaped_gap_m
from motion.robot import RobotModel, grasp_height_m, horizontal_approach, horizontal_ik
from tamp.actions import BLOCKED, MANIPULABLE, OUT_OF_REACH
from tamp.cache import BoundedCache
from tamp.corridor_reach import CorridorReach
from tamp.geometry import Pose2, Shape
from tamp.manipulation import ArmGeometry
from tamp.robot_file import RobotSpec
from tamp.search_planner import CACHE_ENTRIES
from tamp.visibility import T_world_base
from tamp.world import Workspace


class _Sweep:
    """Arm link geometries (world frame) along one approach, with bounding spheres."""

    def __init__(self, geoms: list[tuple[object, np.ndarray, float]]) -> None:
        self.geoms = [(g, coal.Transform3s(T[:3, :3], T[:3, 3])) for g, T, _ in geoms]
        self.centres = np.array([T[:3, 3] for _, T, _ in geoms])
        self.radii = np.array([r for _, _, r in geoms])


class CoalReach:
    """IK reachability and coal collision of the horizontal approach, behind tamp's ReachChecker."""

    def __init__(
        self,
        robot: RobotModel,
        robot_poses: Sequence[Pose2],
        workspace: Workspace,
        corridor: CorridorReach,
        grasp_height_fraction: float,
        max_grasp_height_m: float,
        approach_offset_m: float,
        clearance_m: float = 0.005,
        step_m: float = 0.02,
    ) -> None:
        self.robot = robot
        self.robot_poses = tuple(robot_poses)
        self.workspace = workspace
        self.corridor = corridor
        self.grasp_height_fraction = grasp_height_fraction
        self.max_grasp_height_m = max_grasp_height_m
        self.approach_offset_m = approach_offset_m
        self.clearance_m = clearance_m
        self.step_m = step_m
        self._request = coal.CollisionRequest()
        self._request.security_margin = clearance_m
        self._request.gjk_initial_guess = coal.GJKInitialGuess.DefaultGuess
        self._sweeps = BoundedCache(CACHE_ENTRIES)
        self._hits = BoundedCache(CACHE_ENTRIES)
        self._boards = [(coal.Box(*size), _translation(centre)) for size, centre in board_boxes(workspace)]
        self._shapes: dict[Shape, object] = {}
        self._data = robot.model.createData()
        # where the motion layer's grasp puts the gripper centre: short of a deep object's centre
        # and of the back board (Approaches.grasp_shift)
        self._approaches = Approaches(
            robot,
            robot_poses,
            workspace,
            corridor.arm,
            grasp_height_fraction,
            max_grasp_height_m,
            approach_offset_m,
            clearance_m,
        )

    @classmethod
    def from_spec(cls, spec: RobotSpec, robot_poses: Sequence[Pose2], workspace: Workspace) -> CoalReach:
        """Unpack the robot file; the geometric corridor it keeps for hidden cells and push sweeps."""
        robot = RobotModel(spec.urdf_path, spec.arm.joints)
        corridor = CorridorReach(workspace, ArmGeometry.from_spec(spec), robot_poses)
        g, m = spec.gripper, spec.motion
        return cls(
            robot,
            robot_poses,
            workspace,
            corridor,
            g.grasp_height_fraction,
            g.max_grasp_height_m,
            m.approach_offset_m,
            m.collision_clearance_m,
        )

    # -- ReachChecker --------------------------------------------------------------------------

    def access(
        self,
        robot_pose: int,
        shape: Shape,
        pose: Pose2,
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> int:
        sweep = self._sweep(robot_pose, shape, pose)
        if sweep is None:
            return OUT_OF_REACH
        mask = self.corridor.corridor_mask(
            robot_pose,
            shape,
            pose,
            to_far_side=self.corridor.reaches_past_near_side(shape, grasping),
            past_far_side=False,
        )
        if mask is not None and (mask & hidden_cells).any():
            return BLOCKED
        if self._hits_boards(robot_pose, shape, pose, sweep):
            return BLOCKED
        for s, p in others:
            if self._hits_object(robot_pose, shape, pose, sweep, s, p):
                return BLOCKED
        return MANIPULABLE

    def access_all(
        self,
        robot_pose: int,
        shape: Shape,
        poses: Sequence[Pose2],
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> list[int]:
        return [self.access(robot_pose, shape, pose, others, hidden_cells, grasping) for pose in poses]

    def push_blocks(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_pose: Pose2
    ) -> bool:
        return self.corridor.push_blocks(robot_pose, shape, pose, direction, other, other_pose)

    def push_blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        return self.corridor.push_blocks_all(robot_pose, shape, pose, direction, other, other_poses)

    def blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        return [self.blocks(robot_pose, shape, pose, other, p) for p in other_poses]

    def in_the_way(
        self, shape: Shape, pose: Pose2, others: Sequence[tuple[Shape, Pose2]], hidden_cells: np.ndarray
    ) -> tuple[int | None, ...]:
        return tuple(
            sum(1 << k for k, (s, p) in enumerate(others) if self.blocks(r, shape, pose, s, p))
            if self.access(r, shape, pose, [], hidden_cells) == MANIPULABLE
            else None
            for r in range(len(self.robot_poses))
        )

    def blocks(self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_pose: Pose2) -> bool:
        sweep = self._sweep(robot_pose, shape, pose)
        return sweep is not None and self._hits_object(robot_pose, shape, pose, sweep, other, other_pose)

    def push_clear(
        self,
        robot_pose: int,
        shape: Shape,
        start: Pose2,
        direction: int,
        path: Sequence[Pose2],
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
    ) -> bool:
        # The push: the object's footprint and the plate along the arc on the grid (as the
        # geometric checker), and the arm reaching every pose of the arc checked with coal.
        if not self.corridor.push_clear(robot_pose, shape, start, direction, path, others, hidden_cells):
            return False
        for p in path:
            sweep = self._sweep(robot_pose, shape, p, to_grasp=False)
            if sweep is None or self._hits_boards(robot_pose, shape, p, sweep, to_grasp=False):
                return False
        return True

    # -- internals -----------------------------------------------------------------------------

    def _sweep(self, robot_pose: int, shape: Shape, pose: Pose2, to_grasp: bool = True) -> _Sweep | None:
        """The arm along the horizontal approach to the motion layer's grasp of the object
        (`to_grasp`), or to its centre (the arm reaching a pose of a push's arc)."""
        key = (robot_pose, shape, pose, to_grasp)
        if key in self._sweeps:
            return self._sweeps[key]
        T_world = T_world_base(self.robot_poses[robot_pose])
        z = self.workspace.min_m[2] + grasp_height_m(
            shape.height_m, self.grasp_height_fraction, self.max_grasp_height_m
        )
        point = np.array([pose.x_m, pose.y_m, z])
        if to_grasp:
            u, shift = self._approaches.grasp_shift(robot_pose, shape, pose)
            point[:2] -= u * shift
        kin = self.robot.kinematics
        approach = horizontal_approach(
            kin,
            np.linalg.inv(T_world),
            point,
            self.workspace.min_m[0] - self.approach_offset_m,
        )
        sweep = None
        if horizontal_ik(kin, approach.grasp_base) is not None:
            d = approach.grasp_base[:2] - np.array(kin.shoulder_xyz_m[:2])
            yaw = math.degrees(math.atan2(d[1], d[0])) + self.robot_poses[robot_pose].yaw_deg
            gap = pre_shaped_gap_m(shape, pose.yaw_deg, yaw, self.clearance_m)
            geoms = []
            for p in approach.points(self.step_m):
                q = horizontal_ik(kin, p)
                if q is None:
                    geoms = None
                    break
                geoms.extend(self._link_geometries(q, T_world, gap))
            sweep = None if geoms is None else _Sweep(geoms)
        self._sweeps.put(key, sweep)
        return sweep

    def _link_geometries(
        self, q: np.ndarray, T_world: np.ndarray, finger_gap_m: float
    ) -> list[tuple[object, np.ndarray]]:
        model, gm = self.robot.model, self.robot.collision_model
        pin.forwardKinematics(model, self._data, q)
        out = []
        for g in gm.geometryObjects:
            link = g.name.rsplit("_", 1)[0]
            if link not in ARM_LINKS:
                continue
            placement = g.placement.homogeneous.copy()
            if link in ("finger_left_link", "finger_right_link"):
                sign = 1.0 if link == "finger_left_link" else -1.0
                placement[1, 3] = sign * (finger_gap_m / 2 + g.geometry.halfSide[1])
            T = T_world @ self._data.oMi[g.parentJoint].homogeneous @ placement
            out.append((g.geometry, T, _bounding_radius(g.geometry)))
        return out

    def _hits_boards(self, robot_pose: int, shape: Shape, pose: Pose2, sweep: _Sweep, to_grasp: bool = True) -> bool:
        key = ("boards", robot_pose, shape, pose, to_grasp)
        hit = self._hits.get(key)
        if hit is None:
            hit = any(self._collide(sweep, box, T, float(np.linalg.norm(box.halfSide))) for box, T in self._boards)
            self._hits.put(key, hit)
        return hit

    def _hits_object(
        self, robot_pose: int, shape: Shape, pose: Pose2, sweep: _Sweep, other: Shape, other_pose: Pose2
    ) -> bool:
        key = (robot_pose, shape, pose, other, other_pose)
        hit = self._hits.get(key)
        if hit is None:
            geom = self._shapes.get(other)
            if geom is None:
                geom = self._shapes[other] = coal_shape(other)
            radius = math.hypot(other.bounding_radius_m, other.height_m / 2)
            hit = self._collide(sweep, geom, object_transform(other, other_pose, self.workspace.min_m[2]), radius)
            self._hits.put(key, hit)
        return hit

    def _collide(self, sweep: _Sweep, geom, T: np.ndarray, radius_m: float) -> bool:
        # Bounding spheres first: only link poses that could touch the obstacle go to coal.
        near = np.nonzero(
            np.linalg.norm(sweep.centres - T[:3, 3], axis=1) <= sweep.radii + radius_m + self.clearance_m
        )[0]
        if len(near) == 0:
            return False
        tf = coal.Transform3s(T[:3, :3], T[:3, 3])
        for i in near:
            link_geom, tf_link = sweep.geoms[i]
            result = coal.CollisionResult()
            if coal.collide(link_geom, tf_link, geom, tf, self._request, result):
                return True
        return False


def _bounding_radius(geom) -> float:
    if isinstance(geom, coal.Box):
        return float(np.linalg.norm(geom.halfSide))
    if isinstance(geom, coal.Cylinder):
        return math.hypot(geom.radius, geom.halfLength)
    raise TypeError(f"unexpected robot collision geometry {type(geom).__name__}")


def _translation(centre: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = centre
    return T
