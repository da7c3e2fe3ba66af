"""Geometric accessibility (thesis 4.2.4): the gripper's straight radial approach corridor on
the floor grid, and the farthest push the shelf allows; the planner's fast `ReachChecker`
(the motion layer's `CoalReach` is the exact one)."""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import numpy as np

from tamp.actions import BLOCKED, MANIPULABLE, OUT_OF_REACH
from tamp.cache import BoundedCache, CacheTables
from tamp.corridor_span import CorridorKernel, corridor_masks, corridor_span
from tamp.geometry import (
    Cylinder,
    Pose2,
    Shape,
    grid_footprint_mask,
    grid_polygon_mask,
    placement_key,
)
from tamp.manipulation import ArmGeometry
from tamp.world import Workspace, inside_workspace

_UNSET = object()
"""A cache's "not computed yet" (None is an answer: a corridor across a board)."""

BOARD_TOLERANCE_M = 0.002
"""A corridor may touch a board by this much (perceived poses are good to a millimetre or two);
the motion layer keeps the real clearance when it plans the approach, m."""


class CorridorReach:
    """Geometric accessibility: the gripper's straight radial approach corridor on the floor grid.

    Out of reach when the grasp point is outside the arm's horizontal reach; blocked when the
    corridor (the object's width plus the fingers and `clearance_m` on each side, at most the
    palm width; from the shelf front to the fingertips) leaves the cell through a side or back
    board, or covers a floor cell of another object (grown by `clearance_m`), or (up to the
    object's far side) of a still-possible target pose.
    """

    def __init__(
        self,
        workspace: Workspace,
        arm: ArmGeometry,
        robot_poses: Sequence[Pose2],
        clearance_m: float = 0.005,
        cache_entries: int = 65536,
    ) -> None:
        self.workspace = workspace
        self.arm = arm
        self.robot_poses = tuple(robot_poses)
        self.clearance_m = clearance_m
        self._cells = workspace.cell_xy()
        kernel = CorridorKernel(arm, workspace, clearance_m, BOARD_TOLERANCE_M)
        self._kernel = kernel if kernel.available() else None
        self._object_masks: BoundedCache = BoundedCache(cache_entries)
        self._corridors: BoundedCache = BoundedCache(cache_entries)
        # The same masks as Python ints (bit k = floor cell k): `a & b` on ints is the hot test
        # of `access`, a few hundred times faster than numpy on arrays this small.
        self._object_tables = CacheTables(cache_entries)  # by shape
        self._corridor_bits: BoundedCache = BoundedCache(cache_entries)
        self._hidden_bits: BoundedCache = BoundedCache(1024)
        # By array identity (the array kept alive beside its bits, so its id is not reused): the
        # search hands the same read-only hidden-cell arrays over and over.
        self._hidden_by_id: BoundedCache = BoundedCache(1024)
        # by (robot pose, shape); a quarter of the bound each, as an entry holds up to two corridors
        self._approach_tables = CacheTables(max(1024, cache_entries // 4))
        self._hands: BoundedCache = BoundedCache(cache_entries)
        self._push_ways: BoundedCache = BoundedCache(cache_entries)
        self._push_way_bits_cache: BoundedCache = BoundedCache(cache_entries)

    def object_mask(self, shape: Shape, pose: Pose2) -> np.ndarray:
        """Floor cells within `clearance_m` (and half a cell: the corridor is sampled at cell
        centres) of the footprint."""
        key = (shape, placement_key(shape, pose))
        hit = self._object_masks.get(key)
        if hit is None:
            hit = grid_footprint_mask(shape, pose, self._cells, margin_m=self.clearance_m + self.workspace.voxel_m / 2)
            self._object_masks.put(key, hit)
        return hit

    def corridor_mask(
        self, robot_pose: int, shape: Shape, pose: Pose2, to_far_side: bool = True, past_far_side: bool = True
    ) -> np.ndarray | None:
        """The approach corridor's floor cells, or None if it crosses a board.

        A grasp reaches in until the fingertips are `fingertip_reach_m` past the grasp point (which
        stops short of the object's centre, `ArmGeometry.grasp_shift_m`, so the fingertips end
        inside its far side), as the motion layer's grasp does; a push only reaches the object's
        side (`to_far_side=False`). With
        `past_far_side=False` the corridor stops at the object's far side: where the fingertips
        pass it, only a possible target pose touching the object could be hit, and the thesis's
        model (4.2.4) does not count that.
        """
        key = (robot_pose, shape, placement_key(shape, pose), to_far_side, past_far_side)
        hit = self._corridors.get(key, _UNSET)
        if hit is not _UNSET:
            return hit
        span = corridor_span(
            self.arm, self.workspace, self.clearance_m, self.robot_poses[robot_pose], shape, pose, to_far_side
        )
        masks = corridor_masks(span, self.workspace, BOARD_TOLERANCE_M, self._cells)
        for past, mask in zip((True, False), masks):
            self._corridors.put(key[:4] + (past,), mask)
        return masks[0] if past_far_side else masks[1]

    def object_bits(self, shape: Shape, pose: Pose2) -> int:
        """`object_mask` as an int (bit k = floor cell k)."""
        return self._object_bits_in(self._object_tables.of(shape), shape, pose)

    def _object_bits_in(self, table: BoundedCache, shape: Shape, pose: Pose2) -> int:
        key = placement_key(shape, pose)
        hit = table.get(key)
        if hit is None:
            hit = table.put(key, mask_bits(self.object_mask(shape, pose)))
        return hit

    def _object_bits_all(self, shape: Shape, poses: Sequence[Pose2]) -> list[int]:
        """`object_bits` at each of `poses`, the lookups inlined: the search asks it of every
        placement of an object against every other object's corridor."""
        table = self._object_tables.of(shape)
        disc = isinstance(shape, Cylinder)
        out = []
        for pose in poses:
            bits = table.get((pose.x_m, pose.y_m) if disc else pose)
            out.append(self._object_bits_in(table, shape, pose) if bits is None else bits)
        return out

    def corridor_bits(
        self, robot_pose: int, shape: Shape, pose: Pose2, to_far_side: bool = True, past_far_side: bool = True
    ) -> int | None:
        key = (robot_pose, shape, placement_key(shape, pose), to_far_side, past_far_side)
        hit = self._corridor_bits.get(key, _UNSET)
        if hit is _UNSET:
            robot = self.robot_poses[robot_pose]
            if self._kernel is not None:
                both = self._kernel.bits(self.arm.shoulder(robot), shape, pose, to_far_side, self._cells)
            else:  # the Python reference
                span = corridor_span(self.arm, self.workspace, self.clearance_m, robot, shape, pose, to_far_side)
                masks = corridor_masks(span, self.workspace, BOARD_TOLERANCE_M, self._cells)
                both = tuple(None if m is None else mask_bits(m) for m in masks)
            for past, bits in zip((True, False), both):
                self._corridor_bits.put(key[:4] + (past,), bits)
            hit = both[0] if past_far_side else both[1]
        return hit

    def hidden_bits(self, hidden_cells: np.ndarray) -> int:
        by_id = self._hidden_by_id.get(id(hidden_cells))
        if by_id is not None and by_id[0] is hidden_cells:
            return by_id[1]
        key = hidden_cells.tobytes()
        hit = self._hidden_bits.get(key)
        if hit is None:
            hit = self._hidden_bits.put(key, mask_bits(hidden_cells))
        if not hidden_cells.flags.writeable:
            self._hidden_by_id.put(id(hidden_cells), (hidden_cells, hit))
        return hit

    def reaches_past_near_side(self, shape: Shape, grasping: bool = False) -> bool:
        """Whether the hand goes in past the object's near side: a grasp's fingers do, whatever the
        object's size; a large object's access is its push's, which stops at its side."""
        return grasping or not self.arm.is_large(shape)

    def _approach(self, robot_pose: int, shape: Shape, pose: Pose2, grasping: bool = False) -> list:
        """What `access` and `blocks` ask of an object at a pose from a robot pose, under one key:
        [in reach, the corridor's bits, the corridor's bits up to the far side] (the last two
        computed when first asked)."""
        return self._approach_in(self._table(robot_pose, shape, grasping), robot_pose, shape, pose)

    def _table(self, robot_pose: int, shape: Shape, grasping: bool) -> BoundedCache:
        return self._approach_tables.of((robot_pose, shape, self.reaches_past_near_side(shape, grasping)))

    def _approach_in(self, table: BoundedCache, robot_pose: int, shape: Shape, pose: Pose2) -> list:
        key = placement_key(shape, pose)
        hit = table.get(key)
        if hit is None:
            robot = self.robot_poses[robot_pose]
            hit = table.put(key, [self.arm.in_reach(robot, pose.x_m, pose.y_m), _UNSET, _UNSET])
        return hit

    def _corridor_of(
        self, approach: list, robot_pose: int, shape: Shape, pose: Pose2, grasping: bool = False
    ) -> int | None:
        if approach[1] is _UNSET:
            approach[1] = self.corridor_bits(
                robot_pose, shape, pose, to_far_side=self.reaches_past_near_side(shape, grasping)
            )
        return approach[1]

    def access(
        self,
        robot_pose: int,
        shape: Shape,
        pose: Pose2,
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> int:
        return self._access_among(
            robot_pose, shape, (pose,), self._obstacle_bits(others), self.hidden_bits(hidden_cells), grasping
        )[0]

    def access_all(
        self,
        robot_pose: int,
        shape: Shape,
        poses: Sequence[Pose2],
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> list[int]:
        return self._access_among(
            robot_pose, shape, poses, self._obstacle_bits(others), self.hidden_bits(hidden_cells), grasping
        )

    def _access_among(
        self, robot_pose: int, shape: Shape, poses: Sequence[Pose2], obstacles: int, hidden: int, grasping: bool
    ) -> list[int]:
        """The access class of the object at each of `poses` among obstacle and hidden cells (bits)."""
        to_far_side = self.reaches_past_near_side(shape, grasping)
        table = self._table(robot_pose, shape, grasping)
        disc = isinstance(shape, Cylinder)
        out = []
        # one loop with the lookups inlined: it runs over every placement of every expansion
        for pose in poses:
            approach = table.get((pose.x_m, pose.y_m) if disc else pose)
            if approach is None:
                approach = self._approach_in(table, robot_pose, shape, pose)
            if not approach[0]:
                out.append(OUT_OF_REACH)
                continue
            corridor = approach[1]
            if corridor is _UNSET:
                corridor = self._corridor_of(approach, robot_pose, shape, pose, grasping)
            if corridor is None or corridor & obstacles:
                out.append(BLOCKED)
                continue
            if hidden:
                near = approach[2]
                if near is _UNSET:
                    near = approach[2] = self.corridor_bits(
                        robot_pose, shape, pose, to_far_side=to_far_side, past_far_side=False
                    )
                if near & hidden:
                    out.append(BLOCKED)
                    continue
            out.append(MANIPULABLE)
        return out

    def _obstacle_bits(self, others: Sequence[tuple[Shape, Pose2]]) -> int:
        """The union of the others' grown floor cells: a corridor is blocked when it meets any."""
        bits = 0
        for s, p in others:
            bits |= self.object_bits(s, p)
        return bits

    def hand_corridor_mask(self, robot_pose: int, x_m: float, y_m: float, fingertips: bool = True) -> np.ndarray | None:
        """The closed hand's radial approach to put its centre at (x, y), as a push makes it: its
        width across the push (`ArmGeometry.push_hand_width_m`) and the clearance to each side,
        from the shelf front to the fingertips (or to the centre); None if it crosses a board."""
        key = (robot_pose, round(x_m, 5), round(y_m, 5), fingertips)
        hit = self._hands.get(key)
        if hit is None:
            far = self.arm.fingertip_reach_m if fingertips else 0.0
            poly = self.arm.corridor(
                self.robot_poses[robot_pose],
                x_m,
                y_m,
                far,
                self.arm.push_hand_width_m / 2 + self.clearance_m,
                self.workspace.min_m[0],
            )
            ws, eps = self.workspace, BOARD_TOLERANCE_M
            crosses = (
                poly[:, 1].min() < ws.min_m[1] - eps
                or poly[:, 1].max() > ws.max_m[1] + eps
                or poly[:, 0].max() > ws.max_m[0] + eps
            )
            hit = self._hands.put(key, (None,) if crosses else (grid_polygon_mask(poly, self._cells),))
        return hit[0]

    def push_blocks(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_pose: Pose2
    ) -> bool:
        way = self._push_way_bits(robot_pose, shape, pose, direction)
        return way is not None and bool(way & self.object_bits(other, other_pose))

    def push_blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        way = self._push_way_bits(robot_pose, shape, pose, direction)
        if way is None:
            return [False] * len(other_poses)
        return [bool(way & bits) for bits in self._object_bits_all(other, other_poses)]

    def _push_way_bits(self, robot_pose: int, shape: Shape, pose: Pose2, direction: int) -> int | None:
        key = (robot_pose, shape, pose, direction)
        hit = self._push_way_bits_cache.get(key, _UNSET)
        if hit is _UNSET:
            way = self._push_way(robot_pose, shape, pose, direction)
            hit = self._push_way_bits_cache.put(key, None if way is None else mask_bits(way))
        return hit

    def _push_way(self, robot_pose: int, shape: Shape, pose: Pose2, direction: int) -> np.ndarray | None:
        """The floor cells the farthest push in `direction` (`farthest_push_deg`, else the
        shortest) needs clear of other objects, as `push_clear` checks them: the closed hand's way
        in beside the object and along the arc, and the object's footprints, with the clearance,
        along it. None if a board is in the way."""
        key = (robot_pose, shape, pose, direction)
        hit = self._push_ways.get(key)
        if hit is None:
            robot = self.robot_poses[robot_pose]
            angle = (
                farthest_push_deg(self.arm, self.workspace, robot, shape, pose, direction)
                or self.arm.push_angles_deg[0]
            )
            path = self.arm.push_path(robot, shape, pose, direction, angle)
            hands = [
                self.hand_corridor_mask(robot_pose, x, y)
                for x, y in self._push_hands(robot_pose, shape, pose, direction, path)
            ]
            way = None
            if all(h is not None for h in hands):
                way = np.logical_or.reduce(
                    hands + [grid_footprint_mask(shape, p, self._cells, margin_m=self.clearance_m) for p in path]
                )
            hit = self._push_ways.put(key, (way,))
        return hit[0]

    def _push_hands(
        self, robot_pose: int, shape: Shape, start: Pose2, direction: int, path: Sequence[Pose2]
    ) -> list[tuple[float, float]]:
        """The closed hand's centre where a push starts, beside the object, and at each pose of
        its arc: the shoulder turns it with the object (as the motion layer plans the push)."""
        robot = self.robot_poses[robot_pose]
        sx, sy = self.arm.shoulder_xy(robot)
        cx, cy, _ = self.arm.push_contact(robot, shape, start, direction)
        turn = math.atan2(path[-1].y_m - sy, path[-1].x_m - sx) - math.atan2(start.y_m - sy, start.x_m - sx)
        out = [(cx, cy)]
        for k in range(1, len(path) + 1):
            c, s = math.cos(turn * k / len(path)), math.sin(turn * k / len(path))
            out.append((sx + c * (cx - sx) - s * (cy - sy), sy + s * (cx - sx) + c * (cy - sy)))
        return out

    def blocks(self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_pose: Pose2) -> bool:
        corridor = self._corridor_of(self._approach(robot_pose, shape, pose), robot_pose, shape, pose)
        return corridor is not None and bool(corridor & self.object_bits(other, other_pose))

    def in_the_way(
        self, shape: Shape, pose: Pose2, others: Sequence[tuple[Shape, Pose2]], hidden_cells: np.ndarray
    ) -> tuple[int | None, ...]:
        bits = [self.object_bits(s, p) for s, p in others]
        hidden = self.hidden_bits(hidden_cells)
        out: list[int | None] = []
        for r in range(len(self.robot_poses)):
            if self._access_among(r, shape, (pose,), 0, hidden, False)[0] != MANIPULABLE:
                out.append(None)
                continue
            corridor = self._corridor_of(self._approach(r, shape, pose), r, shape, pose)
            out.append(sum(1 << k for k, b in enumerate(bits) if corridor & b))
        return tuple(out)

    def blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        corridor = self._corridor_of(self._approach(robot_pose, shape, pose), robot_pose, shape, pose)
        if corridor is None:
            return [False] * len(other_poses)
        return [bool(corridor & bits) for bits in self._object_bits_all(other, other_poses)]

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
        objects = np.zeros_like(hidden_cells)
        for s, p in others:
            objects |= self.object_mask(s, p)
        robot = self.robot_poses[robot_pose]
        # The closed hand enters beside the object where the push starts, radially, and the
        # shoulder sweeps it (and the arm behind it) along the arc: those corridors must be clear
        # of the others; of a possible target pose only where the hand's centre passes (as a
        # grasp's corridor stops at the object's far side for them).
        for x, y in self._push_hands(robot_pose, shape, start, direction, path):
            hand = self.hand_corridor_mask(robot_pose, x, y)
            if hand is None or np.any(hand & objects):
                return False
            if hidden_cells.any() and np.any(
                self.hand_corridor_mask(robot_pose, x, y, fingertips=False) & hidden_cells
            ):
                return False
        for pose in path:
            if not self.arm.in_reach(robot, pose.x_m, pose.y_m):
                return False
            # The object keeps its clearance from other objects; a possible target pose is hit
            # only if the footprint itself covers its cells.
            if np.any(grid_footprint_mask(shape, pose, self._cells, margin_m=self.clearance_m) & objects):
                return False
            if np.any(grid_footprint_mask(shape, pose, self._cells) & hidden_cells):
                return False
        return True


def mask_bits(mask: np.ndarray) -> int:
    """A boolean array as an int, bit k set where the flattened array is True."""
    return int.from_bytes(np.packbits(mask.ravel(), bitorder="little").tobytes(), "little")


PUSH_BOARD_MARGIN_M = 0.01
"""How far short of a side board the farthest push leaves the object, m (execution errs)."""


@functools.lru_cache(maxsize=16384)
def farthest_push_deg(
    arm: ArmGeometry, workspace: Workspace, robot: Pose2, shape: Shape, pose: Pose2, direction: int
) -> float | None:
    """Beyond the thesis's fixed angles, the push as far as the shelf allows (whole degrees,
    PUSH_BOARD_MARGIN_M short of the side board); None if not even the shortest fits. A wide
    object pushed aside by a fixed angle may still hide, at its new place, what stood behind it,
    and then cannot be pushed back."""
    lo, hi = arm.push_angles_deg[0], arm.push_angles_deg[-1]
    best = None
    # The arc leads away from the middle of the shelf: once out, farther stays out.
    for angle in range(int(math.ceil(lo)), int(math.floor(hi)) + 1):
        if not all(
            inside_workspace(workspace, shape, p, PUSH_BOARD_MARGIN_M)
            for p in arm.push_path(robot, shape, pose, direction, float(angle))
        ):
            break
        best = float(angle)
    return best
