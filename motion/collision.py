"""coal collision checking of the arm (and a held object) against the shelf's boards and objects
and the robot's own body.

The robot is modelled fixed at its base; the world is expressed in the base frame of the
robot pose being checked. Every collision request has `enable_cached_gjk_guess = False`:
reusing one GeometryData with coal's cached GJK guess missed real collisions (up to 47 mm
deep, cylinder pairs; ecosystem-notes.md). So every request starts GJK from the default
guess (`gjk_initial_guess = DefaultGuess`, which replaces the deprecated
`enable_cached_gjk_guess = False`), and a test compares a reused world with fresh ones.
"""

from __future__ import annotations

from collections.abc import Sequence

import coal
import numpy as np
import pinocchio as pin

from motion.robot import RobotModel
from tamp.geometry import Box, Cylinder, Pose2, Shape
from tamp.manipulation import width_across
from tamp.world import Workspace

ARM_LINKS = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_link",
    "gripper_link",
    "finger_left_link",
    "finger_right_link",
)
FINGER_LINKS = ("finger_left_link", "finger_right_link")
BODY_CLEAR_LINKS = tuple(link for link in ARM_LINKS if link != "shoulder_link")
"""The links checked against the robot's own body (base, torso, head): all but the shoulder,
which turns on its mount beside the torso, 5 cm from it whatever the joints (ario.urdf)."""
STRADDLE_CONTACT_M = 0.005
"""How deep the palm may press into an object it grasps (contact, not collision), m: a 66 mm
bottle centred between the fingers touches the palm face 3 mm deep (ario.urdf)."""
KEEP_OUT_CONTACT_M = 0.005
"""How deep the arm or a held object may enter where the target may still stand, m (no
clearance there): those regions are whole 1 cm floor cells, up to half a cell beyond the
footprints of the poses they stand for, and may reach the surface of the object beside them;
a grasped object drawn back from a possible pose right behind it (a joint-space segment, a few
millimetres off the straight line) would otherwise "collide" with it."""


def pre_shaped_gap_m(shape: Shape, yaw_deg: float, approach_yaw_deg: float, clearance_m: float) -> float:
    """Finger opening for a grasp: the object's width across the fingers as it stands, plus the
    clearance on each side (what the planner's approach corridor assumes)."""
    return width_across(shape, yaw_deg - approach_yaw_deg) + 2 * clearance_m


def coal_shape(shape: Shape):
    """The coal geometry of an upright object, centred at its footprint centre and mid-height."""
    if isinstance(shape, Cylinder):
        return coal.Cylinder(shape.radius_m, shape.height_m)
    if isinstance(shape, Box):
        return coal.Box(*shape.size_m)
    poly = shape.local_polygon()
    h = shape.height_m / 2
    pts = [np.array([x, y, z]) for x, y in poly for z in (-h, h)]
    return coal.Convex.convexHull(pts, False, "")


def object_transform(shape: Shape, pose: Pose2, floor_z_m: float) -> np.ndarray:
    """T_world_object of the coal geometry (its origin at mid-height)."""
    T = np.eye(4)
    c, s = np.cos(pose.yaw_rad), np.sin(pose.yaw_rad)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = [pose.x_m, pose.y_m, floor_z_m + shape.height_m / 2]
    return T


def board_boxes(workspace: Workspace) -> list[tuple[np.ndarray, np.ndarray]]:
    """(size, centre) of the boards around the cell, global frame (coal boxes are centred)."""
    return [(np.subtract(hi, lo), np.add(hi, lo) / 2) for lo, hi in workspace.boards()]


class CollisionWorld:
    """The arm at one robot base pose among the boards and objects, beside its own base, torso and
    head, optionally holding an object.

    `check(q)` answers "is this arm configuration in collision (within the clearance)?".
    """

    def __init__(
        self,
        robot: RobotModel,
        T_world_base: np.ndarray,
        workspace: Workspace,
        objects: Sequence[tuple[Shape, Pose2]],
        clearance_m: float = 0.005,
        held: tuple[Shape, np.ndarray] | None = None,
        cached_gjk_guess: bool = False,
        finger_gap_m: float | None = None,
        straddled: Sequence[tuple[Shape, Pose2]] = (),
        keep_out: Sequence[tuple[Shape, Pose2]] = (),
        segment_memo: dict | None = None,
        held_clearance_m: float | None = None,
    ) -> None:
        """`straddled`: objects the fingers may enclose (the one being grasped, or just set down):
        obstacles for every other link, palm included, which may touch them (STRADDLE_CONTACT_M).
        `keep_out`: where the target may still stand (upright boxes over its possible poses):
        obstacles for the arm and a held object, not for the fingertips, which may pass an
        object's far side into them (the thesis's model, 4.2.4; `CorridorReach` agrees).
        `held_clearance_m`: the held object's margin from the side, top and back boards and the
        objects (default `clearance_m`): in the hand it strays from where this model carries it.
        `segment_memo`: a dict shared by worlds of one robot, where `segment_free` keeps which
        obstacles (by kind, shape and pose) a segment was found clear of."""
        self.robot = robot
        self.finger_gap_m = finger_gap_m
        """How far apart the fingers stand in this world, m (None: the URDF's, fully open)."""
        model = robot.model
        gm = robot.collision_model.copy()  # its own objects and placements: the URDF is parsed once
        T_base_world = np.linalg.inv(T_world_base)
        arm_ids = [i for i, g in enumerate(gm.geometryObjects) if g.name.rsplit("_", 1)[0] in ARM_LINKS]
        # The robot's own body: a joint-space path may fold the hand back into the torso or the base.
        body_ids = [i for i, g in enumerate(gm.geometryObjects) if g.name.rsplit("_", 1)[0] not in ARM_LINKS]
        if finger_gap_m is not None:
            # The URDF's fingers stand fully open; a pre-shaped grasp opens them just past the object.
            for g in gm.geometryObjects:
                link = g.name.rsplit("_", 1)[0]
                if link in ("finger_left_link", "finger_right_link"):
                    half_thickness = g.geometry.halfSide[1]
                    sign = 1.0 if link == "finger_left_link" else -1.0
                    placement = g.placement.copy()
                    placement.translation = np.array(
                        [placement.translation[0], sign * (finger_gap_m / 2 + half_thickness), placement.translation[2]]
                    )
                    g.placement = placement
        obstacle_ids = []
        for k, (size, centre) in enumerate(board_boxes(workspace)):
            T = np.eye(4)
            T[:3, 3] = centre
            obstacle_ids.append(
                gm.addGeometryObject(pin.GeometryObject(f"board_{k}", 0, 0, pin.SE3(T_base_world @ T), coal.Box(*size)))
            )
        floor = workspace.min_m[2]
        self._T_base_world, self._floor_m = T_base_world, floor
        object_ids = []
        for k, (shape, pose) in enumerate(objects):
            T = T_base_world @ object_transform(shape, pose, floor)
            object_ids.append(
                gm.addGeometryObject(pin.GeometryObject(f"object_{k}", 0, 0, pin.SE3(T), coal_shape(shape)))
            )
        obstacle_ids += object_ids
        straddled_ids = []
        for k, (shape, pose) in enumerate(straddled):
            T = T_base_world @ object_transform(shape, pose, floor)
            straddled_ids.append(
                gm.addGeometryObject(pin.GeometryObject(f"straddled_{k}", 0, 0, pin.SE3(T), coal_shape(shape)))
            )
        keep_out_ids = []
        for k, (shape, pose) in enumerate(keep_out):
            T = T_base_world @ object_transform(shape, pose, floor)
            keep_out_ids.append(
                gm.addGeometryObject(pin.GeometryObject(f"hidden_{k}", 0, 0, pin.SE3(T), coal_shape(shape)))
            )
        # What `place` moves: each kind's geometry ids and shapes, in the order given, and the pose
        # of each geometry id.
        kinds = ((object_ids, objects), (straddled_ids, straddled), (keep_out_ids, keep_out))
        self._movable = tuple((tuple(ids), tuple(shape for shape, _ in items)) for ids, items in kinds)
        self._poses = {i: pose for ids, items in kinds for i, (_, pose) in zip(ids, items)}
        self._shape_of = {i: shape for ids, items in kinds for i, (shape, _) in zip(ids, items)}
        moving, held_id = list(arm_ids), None
        if held is not None:
            shape, T_gripper_object = held
            joint = model.njoints - 1  # wrist roll carries the gripper
            T_joint_gripper = robot.model.frames[robot.gripper_frame].placement.homogeneous
            held_id = gm.addGeometryObject(
                pin.GeometryObject(
                    "held", joint, robot.gripper_frame, pin.SE3(T_joint_gripper @ T_gripper_object), coal_shape(shape)
                )
            )
            moving.append(held_id)
        margins = []  # each pair's security margin, in the order the pairs are added
        floor_id = obstacle_ids[0]  # board_boxes: the floor first; a held object is lifted off it by lift_m
        for a in moving:
            for b in obstacle_ids:
                gm.addCollisionPair(pin.CollisionPair(a, b))
                held_margin = a == held_id and b != floor_id and held_clearance_m is not None
                margins.append(held_clearance_m if held_margin else clearance_m)
        for a in moving:
            if a == held_id or gm.geometryObjects[a].name.rsplit("_", 1)[0] in BODY_CLEAR_LINKS:
                for b in body_ids:
                    gm.addCollisionPair(pin.CollisionPair(a, b))
                    margins.append(clearance_m)
        for a in moving:
            if gm.geometryObjects[a].name.rsplit("_", 1)[0] not in FINGER_LINKS:
                for b in keep_out_ids:
                    gm.addCollisionPair(pin.CollisionPair(a, b))
                    margins.append(-KEEP_OUT_CONTACT_M)
        for a in arm_ids:
            if gm.geometryObjects[a].name.rsplit("_", 1)[0] not in FINGER_LINKS:
                for b in straddled_ids:
                    gm.addCollisionPair(pin.CollisionPair(a, b))
                    margins.append(-STRADDLE_CONTACT_M)
        self.geom_model = gm
        self.geom_data = pin.GeometryData(gm)
        self._memo = segment_memo
        self._moving_key = (
            T_world_base.tobytes(),
            clearance_m,
            held_clearance_m,
            None if held is None else (held[0], np.asarray(held[1]).tobytes()),
            finger_gap_m,
        )
        self._pairs_of: dict[int, list[int]] = {}  # obstacle geometry id -> its pair indices
        for k, pair in enumerate(gm.collisionPairs):
            self._pairs_of.setdefault(pair.second, []).append(k)
        self._kind = {i: "board" for i in obstacle_ids if i not in self._poses}
        self._kind.update({i: "body" for i in body_ids})
        self._kind.update(
            {
                i: kind
                for kind, ids in zip(("object", "straddled", "hidden"), (object_ids, straddled_ids, keep_out_ids))
                for i in ids
            }
        )
        guess = coal.GJKInitialGuess.CachedGuess if cached_gjk_guess else coal.GJKInitialGuess.DefaultGuess
        for req, margin in zip(self.geom_data.collisionRequests, margins):
            req.gjk_initial_guess = guess  # the successor of enable_cached_gjk_guess = False
            req.security_margin = margin
        self.data = model.createData()
        self.checks = 0

    def layout(self) -> tuple[tuple[Shape, ...], ...]:
        """The shapes of the objects, straddled objects and keep-out boxes, in order: the worlds
        `place` can turn this one into."""
        return tuple(shapes for _, shapes in self._movable)

    def place(
        self,
        objects: Sequence[tuple[Shape, Pose2]],
        straddled: Sequence[tuple[Shape, Pose2]] = (),
        keep_out: Sequence[tuple[Shape, Pose2]] = (),
    ) -> None:
        """Move the objects, straddled objects and keep-out boxes to new poses: the world then
        answers as one built with them (same `layout`), without building its pairs again."""
        for (ids, shapes), items in zip(self._movable, (objects, straddled, keep_out)):
            if tuple(shape for shape, _ in items) != shapes:
                raise ValueError("place: the shapes must be the world's layout, in order")
            for i, (shape, pose) in zip(ids, items):
                if self._poses[i] != pose:  # most arrangements differ in an object or two
                    T = self._T_base_world @ object_transform(shape, pose, self._floor_m)
                    self.geom_model.geometryObjects[i].placement = pin.SE3(T)
                    self._poses[i] = pose

    def check(self, q: np.ndarray) -> bool:
        """True when the configuration collides."""
        self.checks += 1
        return bool(
            pin.computeCollisions(
                self.robot.model, self.data, self.geom_model, self.geom_data, np.asarray(q, dtype=float), True
            )
        )

    def contacts(self, q: np.ndarray) -> list[tuple[str, str]]:
        """(moving, obstacle) geometry names of every pair in collision: links are `<link>_<k>`,
        obstacles `board_<k>`, `object_<k>` and `hidden_<k>` (in the order given) or the robot's own
        body's links (`torso_link_0`), a held object `held`."""
        self.checks += 1
        pin.computeCollisions(
            self.robot.model, self.data, self.geom_model, self.geom_data, np.asarray(q, dtype=float), False
        )
        names = self.geom_model.geometryObjects
        return [
            (names[p.first].name, names[p.second].name)
            for p, r in zip(self.geom_model.collisionPairs, self.geom_data.collisionResults)
            if r.isCollision()
        ]

    def segment_free(self, q_a: np.ndarray, q_b: np.ndarray, step_rad: float = 0.01) -> bool:
        """Whether the straight joint-space segment is free, checked every `step_rad` of the largest joint."""
        q_a, q_b = np.asarray(q_a, dtype=float), np.asarray(q_b, dtype=float)
        n = max(1, int(np.ceil(np.max(np.abs(q_b - q_a)) / step_rad)))
        if self._memo is None:
            return not any(self.check(q_a + (q_b - q_a) * (k / n)) for k in range(n + 1))
        # Each obstacle's pairs answer alone, so obstacles this segment was already found clear of
        # (as they stand now) need no check: only the pairs of the others are active for it.
        segment = (self._moving_key, q_a.tobytes(), q_b.tobytes(), step_rad)
        unknown = [i for i in self._pairs_of if (segment, self._identity(i)) not in self._memo]
        if not unknown:
            return True
        data, partial = self.geom_data, len(unknown) < len(self._pairs_of)
        if partial:
            data.deactivateAllCollisionPairs()
            for i in unknown:
                for k in self._pairs_of[i]:
                    data.activateCollisionPair(k)
        try:
            free = not any(self.check(q_a + (q_b - q_a) * (k / n)) for k in range(n + 1))
        finally:
            if partial:
                for k in range(len(self.geom_model.collisionPairs)):
                    data.activateCollisionPair(k)
        if free:
            if len(self._memo) > 500_000:
                self._memo.clear()
            for i in unknown:
                self._memo[(segment, self._identity(i))] = True
        return free

    def _identity(self, geometry_id: int) -> tuple:
        """What an obstacle's collisions depend on besides the moving links: its kind (its pairs'
        margin), and for all but a board its shape and pose."""
        kind = self._kind[geometry_id]
        if kind in ("board", "body"):
            return (kind, geometry_id)
        return (kind, self._shape_of[geometry_id], self._poses[geometry_id])
