"""Actions (thesis 4.2.1), their timing and the accessibility they need (4.2.4).

Timing and reachability are protocols: tamp defines them, `motion` implements them with
OMPL and coal; here are the thesis's fixed times. The geometric reach checker (the swept
approach corridor on the floor grid) is `tamp.corridor_reach`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tamp.geometry import (
    Pose2,
    Shape,
)

OUT_OF_REACH, BLOCKED, MANIPULABLE = -1, 0, 1


@dataclass(frozen=True, slots=True)
class Move:
    """Platform move to a robot pose candidate; observe after it."""

    to_pose: int
    kind = "move"


@dataclass(frozen=True, slots=True)
class GraspPlace:
    """Grasp an object, observe while holding it, place it at `place` (same robot pose)."""

    obj: int
    place: Pose2
    kind = "grasp_place"


@dataclass(frozen=True, slots=True)
class Place:
    """Place the object already in the gripper (grasp planning, 4.3.3)."""

    obj: int
    place: Pose2
    kind = "place"


@dataclass(frozen=True, slots=True)
class PushAside:
    """Push a large object along the arm's arc; observe after the push."""

    obj: int
    direction: int
    """+1 counter-clockwise, -1 clockwise."""
    angle_deg: float
    to: Pose2
    kind = "push_aside"


@dataclass(frozen=True, slots=True)
class GraspTarget:
    """Grasp the revealed target from the current robot pose."""

    kind = "grasp_target"


Action = Move | GraspPlace | Place | PushAside | GraspTarget

MotionCheck = Callable[[int, Action, tuple, tuple], bool]
"""Whether the arm can make an action from a robot pose among objects, keeping out of hidden
boxes (the arguments of `ActionTimer.time_s`): a motion planner's answer."""

_ACTIONS = {c.kind: c for c in (Move, GraspPlace, Place, PushAside, GraspTarget)}


def action_to_dict(action: Action) -> dict:
    """An action as JSON data with exact floats (`action_from_dict` gives it back equal)."""
    d: dict = {"kind": action.kind}
    for name in getattr(action, "__slots__", ()):
        v = getattr(action, name)
        d[name] = [v.x_m, v.y_m, v.yaw_deg] if isinstance(v, Pose2) else v
    return d


def describe(action: Action) -> str:
    """The action in words, as the runtime's events give it (objects numbered from 1)."""
    if isinstance(action, Move):
        return f"move to pose {action.to_pose}"
    if isinstance(action, GraspPlace):
        return f"grasp object {action.obj + 1} and place it at ({action.place.x_m:.3f}, {action.place.y_m:.3f})"
    if isinstance(action, Place):
        return f"place object {action.obj + 1}"
    if isinstance(action, PushAside):
        return f"push object {action.obj + 1} {'ccw' if action.direction > 0 else 'cw'} by {action.angle_deg:g} deg"
    return "grasp the target"


def action_from_dict(d: dict) -> Action:
    cls = _ACTIONS[d["kind"]]
    return cls(**{k: Pose2(*v) if isinstance(v, list) else v for k, v in d.items() if k != "kind"})


class ActionTimer(Protocol):
    """How long an action takes from a robot pose among objects: a lower bound first, the real
    time on demand. `objects` are (shape, pose) before the action, as the node orders them;
    `hidden` are upright boxes (shape, pose) over where the target may still stand, which the
    arm must not sweep (`tamp.hidden.cell_boxes`; a motion planner's concern, fixed times
    ignore them)."""

    lazy: bool
    """True when `time_s` is costly and the search should ask for it only on the best path (motion
    plans, which keep out of `hidden`); False for times of the action alone, asked without `hidden`."""

    def lower_bound_s(self, robot_pose: int, action: Action, objects: tuple) -> float:
        """A time never above `time_s` for the same question."""
        ...

    def time_s(self, robot_pose: int, action: Action, objects: tuple, hidden: tuple = ()) -> float | None:
        """The action's time, or None when no motion achieves it (the edge is dropped)."""
        ...

    def min_manipulation_s(self) -> float:
        """The least time any object manipulation takes (for heuristics)."""
        ...

    def manipulation_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        """A bound never above the time of any grasp-and-place or push of this object from this pose."""
        ...

    def motions(
        self, robot_pose: int, action: Action, objects: tuple, hidden: tuple = ()
    ) -> tuple[tuple[str, float], ...]:
        """The named motions an action is made of, with their durations (empty for fixed times)."""
        ...

    motion_plans: int
    """How many actions were evaluated with real motion plans."""

    def min_action_s(self) -> float:
        """The least time any action takes (for heuristics)."""
        ...


@dataclass(frozen=True)
class FixedTimes:
    """The thesis's constant action times (5.1)."""

    move_s: float = 45.0
    grasp_place_s: float = 80.0
    push_aside_s: float = 60.0
    grasp_target_s: float = 80.0
    spread_max_m: float | None = None
    """The gripper's widest opening, m: an object narrower than it can only be grasped, never
    pushed (3.2), so its manipulation costs a grasp-and-place; None: any object may be pushed."""

    def _of(self, action: Action) -> float:
        if isinstance(action, Move):
            return self.move_s
        if isinstance(action, (GraspPlace, Place)):
            # A place alone (grasp planning with the object already held) costs the whole action:
            # the thesis times actions, not their halves.
            return self.grasp_place_s
        if isinstance(action, PushAside):
            return self.push_aside_s
        return self.grasp_target_s

    lazy = False
    motion_plans = 0

    def motions(
        self, robot_pose: int, action: Action, objects: tuple = (), hidden: tuple = ()
    ) -> tuple[tuple[str, float], ...]:
        return ()

    def lower_bound_s(self, robot_pose: int, action: Action, objects: tuple = ()) -> float:
        return self._of(action)

    def time_s(self, robot_pose: int, action: Action, objects: tuple = (), hidden: tuple = ()) -> float | None:
        return self._of(action)

    def min_manipulation_s(self) -> float:
        return min(self.grasp_place_s, self.push_aside_s)

    def manipulation_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        if self.spread_max_m is not None and 2 * shape.bounding_radius_m <= self.spread_max_m:
            return self.grasp_place_s
        return min(self.grasp_place_s, self.push_aside_s)

    def min_action_s(self) -> float:
        return min(self.move_s, self.grasp_place_s, self.push_aside_s, self.grasp_target_s)


class ReachChecker(Protocol):
    """Accessibility of objects for the arm (4.2.4); obstacles are the other objects and hidden cells."""

    def access(
        self,
        robot_pose: int,
        shape: Shape,
        pose: Pose2,
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> int:
        """OUT_OF_REACH, BLOCKED or MANIPULABLE for grasping or pushing the object at `pose`; with
        `grasping`, for grasping it: the fingers reach in past a large object's near side, where
        its push stops (for a small object the two are the same)."""
        ...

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
        """Whether the hand can reach the object's side at `start`, push it along `path` (an arc,
        `direction` +1 ccw) and retreat, without collision."""
        ...

    def blocks(self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_pose: Pose2) -> bool:
        """Whether `other` at `other_pose` is in the way of manipulating the object at `pose`."""
        ...

    def push_blocks(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_pose: Pose2
    ) -> bool:
        """Whether `other` is in the way of the farthest push of the object in `direction`: of the
        hand's way in beside it, its sweep along the arc, or the object's own way."""
        ...

    def access_all(
        self,
        robot_pose: int,
        shape: Shape,
        poses: Sequence[Pose2],
        others: Sequence[tuple[Shape, Pose2]],
        hidden_cells: np.ndarray,
        grasping: bool = False,
    ) -> list[int]:
        """`access` of the object at each of `poses` among the same others: what the search asks
        of every placement of one object."""
        ...

    def blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        """`blocks` with `other` at each of `other_poses`."""
        ...

    def in_the_way(
        self, shape: Shape, pose: Pose2, others: Sequence[tuple[Shape, Pose2]], hidden_cells: np.ndarray
    ) -> tuple[int | None, ...]:
        """Per robot pose, which of `others` are in the way of grasping or pushing the object at
        `pose` (bit k: others[k], as `blocks` says), or None where nothing moved would let the arm
        at it (out of reach, a board, or `hidden_cells` in its way)."""
        ...

    def push_blocks_all(
        self, robot_pose: int, shape: Shape, pose: Pose2, direction: int, other: Shape, other_poses: Sequence[Pose2]
    ) -> list[bool]:
        """`push_blocks` with `other` at each of `other_poses`."""
        ...


def access_columns(
    reach: ReachChecker,
    n_poses: int,
    shapes: Sequence[Shape],
    poses: tuple[Pose2, ...],
    j: int,
    placed: Sequence[Pose2],
    base: dict,
    hidden_cells: np.ndarray,
    placed_from: int = -1,
) -> list[list[int]]:
    """The access class of every object from every robot pose (r-major, as the ACS) once object j
    stands at each of `placed`, one list over the placements per entry: j itself asked at all its
    placements at once, every other object only against j's new pose, from `base` (its access
    with j out of the shelf). `placed_from`: a robot pose from which every placement is already
    known manipulable among the same objects and hidden cells (the placements were chosen so)."""
    others = [(s, p) for k, (s, p) in enumerate(zip(shapes, poses)) if k != j]
    columns: list[list[int]] = []
    for r in range(n_poses):
        for k in range(len(shapes)):
            if k == j:
                columns.append(
                    [MANIPULABLE] * len(placed)
                    if r == placed_from
                    else reach.access_all(r, shapes[j], placed, others, hidden_cells)
                )
            elif base[(r, k)] == MANIPULABLE:
                blocked = reach.blocks_all(r, shapes[k], poses[k], shapes[j], placed)
                columns.append([BLOCKED if b else MANIPULABLE for b in blocked])
            else:
                columns.append([base[(r, k)]] * len(placed))
    return columns
