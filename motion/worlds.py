"""The collision worlds of one robot's arm motions at its candidate base poses: pooled for timing
(one world per layout, moved to each arrangement) or kept per arrangement for the runtime, which
re-checks a path in the world it was planned in before it sends it."""

from __future__ import annotations

from collections.abc import Sequence

from motion.collision import CollisionWorld
from motion.robot import RobotModel
from tamp.geometry import Pose2, Prism
from tamp.visibility import T_world_base
from tamp.world import Workspace

Objects = tuple  # (shape, pose) pairs, as `motion.scripts.Objects`


class MotionWorlds:
    """Collision worlds by robot pose, obstacles, held object, straddled objects, finger gap and
    keep-out boxes; their straight segments remembered per obstacle across all of them."""

    def __init__(
        self,
        robot: RobotModel,
        robot_poses: Sequence[Pose2],
        workspace: Workspace,
        clearance_m: float,
        held_clearance_m: float,
        held_prism_clearance_m: float | None = None,
        max_entries: int = 4096,
    ) -> None:
        """`held_clearance_m`: a held object's margin on a carry, the motions planned through free
        space, where it strays in the fingers; on the straight moves out of and into its place
        it keeps the collision clearance, as the planner's reach and placements do.
        `held_prism_clearance_m`: a held prism's margin on a carry, as the closing fingers may turn
        it and it strays further (None: as any other object's); on the straight moves it keeps
        `held_clearance_m`."""
        self.robot, self.robot_poses, self.workspace = robot, tuple(robot_poses), workspace
        self.clearance_m, self.held_clearance_m = clearance_m, held_clearance_m
        self.held_prism_clearance_m = held_prism_clearance_m
        self.max_entries = max_entries
        self._kept: dict[tuple, CollisionWorld] = {}
        self._pool: dict[tuple, CollisionWorld] = {}
        self._segment_memo: dict = {}  # shared by every world (`CollisionWorld.segment_free`)

    def world(
        self,
        robot_pose: int,
        obstacles: Objects,
        held,
        straddled: Objects = (),
        finger_gap_m: float | None = None,
        keep_out: Objects = (),
        pooled: bool = False,
        carry: bool = True,
    ) -> CollisionWorld:
        """The collision world of one motion. Pooled: one world per robot pose, held object, finger
        gap and shapes, moved to these poses (`CollisionWorld.place`), valid until the next pooled
        request; otherwise one per arrangement, kept. `carry`: a motion through free space, on
        which a held object keeps `held_clearance_m` (else a straight move out of or into its place)."""
        held_key = None if held is None else (held[0], held[1].tobytes())
        margin = self.held_margin_m(held, carry)
        if pooled:
            layout = tuple(tuple(shape for shape, _ in items) for items in (obstacles, straddled, keep_out))
            key = (robot_pose, held_key, margin, finger_gap_m, layout)
            world = self._pool.get(key)
            if world is None:
                world = self._put(
                    self._pool, key, self._build(robot_pose, obstacles, held, straddled, finger_gap_m, keep_out, margin)
                )
            else:
                world.place(obstacles, straddled, keep_out)
            return world
        key = (robot_pose, obstacles, held_key, margin, straddled, finger_gap_m, keep_out)
        world = self._kept.get(key)
        if world is None:
            world = self._put(
                self._kept, key, self._build(robot_pose, obstacles, held, straddled, finger_gap_m, keep_out, margin)
            )
        return world

    def held_margin_m(self, held, carry: bool) -> float:
        """A held object's margin from the boards and the other objects, m (with none held, one
        value: it keys the pooled worlds, which need not differ by it)."""
        if held is None:
            return self.clearance_m
        prism = isinstance(held[0], Prism) and self.held_prism_clearance_m is not None
        if carry:
            return self.held_prism_clearance_m if prism else self.held_clearance_m
        return self.held_clearance_m if prism else self.clearance_m

    def _put(self, table: dict, key: tuple, world: CollisionWorld) -> CollisionWorld:
        if len(table) > self.max_entries:
            table.clear()
        table[key] = world
        return world

    def _build(
        self,
        robot_pose: int,
        obstacles: Objects,
        held,
        straddled: Objects,
        finger_gap_m: float | None,
        keep_out: Objects,
        held_clearance_m: float,
    ) -> CollisionWorld:
        return CollisionWorld(
            self.robot,
            T_world_base(self.robot_poses[robot_pose]),
            self.workspace,
            obstacles,
            self.clearance_m,
            held,
            finger_gap_m=finger_gap_m,
            straddled=straddled,
            keep_out=keep_out,
            segment_memo=self._segment_memo,
            held_clearance_m=held_clearance_m,
        )
