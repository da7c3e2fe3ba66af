"""What a run has learnt that the planner cannot know: actions execution found infeasible, and
poses whose views already saw the objects as they stand.

Execution bans an action by what decides its failure, not by its exact poses, which perception
re-estimates by millimetres from view to view:
- an arm action with no motion plan, in the world (objects to the centimetre) it failed in;
- a grasp that fails with the shelf otherwise empty (a board, the reach), or whose fingers
  closed on nothing, whatever else stands around its object (`GraspAloneKey`);
- a grasp from which `PLACEMENTS_BEFORE_GRASP_BAN` placements failed, wherever the object would
  go (`GraspKey`);
- while searching, a move back to a pose that has seen the objects as they stand (its view is
  in the world model already, so the move cannot reveal what the model says it would).

`ExcludingTimes` is the planner's side: a timer without the banned edges. Bans travel to plan
workers as JSON (`bans_to_json`), in the form recordings keep.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from tamp.actions import Action, GraspPlace, GraspTarget, Move, Place, PushAside, describe
from tamp.errors import NoPlanFound

MAX_BANS = 50
"""Bans after which a run gives up: the shelf admits nothing the arm can make."""
PLACEMENTS_BEFORE_GRASP_BAN = 3
"""Placements of one object from one pose that may fail (no arm motion) in the same world before
its grasp from there is banned whatever the placement."""
REVISIT_TOLERANCE_M = 0.02
"""How far apart two estimates of the same objects may be and still be the same arrangement, m
(as the runtime's check of a prediction)."""

World = tuple[tuple[float, float], ...]
"""The objects' (x, y) to the centimetre, in the plan's order."""


@dataclass(frozen=True)
class MoveKey:
    to_pose: int


@dataclass(frozen=True)
class PushKey:
    obj: int
    direction: int
    angle_deg: int


@dataclass(frozen=True)
class PlaceKey:
    """A grasp-and-place or a place, by its placement to the centimetre."""

    kind: str
    obj: int
    x_m: float
    y_m: float


@dataclass(frozen=True)
class TargetGraspKey:
    pass


@dataclass(frozen=True)
class GraspKey:
    """The grasp of an object from a pose, wherever it would be placed."""

    obj: int


@dataclass(frozen=True)
class GraspAloneKey:
    """The grasp of an object (None: the target) standing where it stands, whatever is around it."""

    obj: int | None


BanKey = MoveKey | PushKey | PlaceKey | TargetGraspKey | GraspKey | GraspAloneKey
_TOLERANT = (MoveKey, GraspKey, GraspAloneKey)
"""Keys matched in worlds within REVISIT_TOLERANCE_M; the others within ROUNDING_TOLERANCE_M."""
ROUNDING_TOLERANCE_M = 0.01
"""How far apart the centimetres of two worlds may be for a ban of an action by its exact poses (a
placement, a push, the target's grasp) to hold in both, m: perception re-estimates poses by
millimetres, and one millimetre across a centimetre's boundary moves a rounded pose by one (random
draw 17: the same infeasible placement planned four times, until the planning time ran out)."""


@dataclass(frozen=True)
class Ban:
    """An action not to plan from `robot_pose` in `world`."""

    robot_pose: int
    key: BanKey
    world: World


def action_key(action: Action) -> BanKey:
    """What an action does, to the centimetre: what it is banned by."""
    if isinstance(action, PushAside):
        return PushKey(action.obj, action.direction, round(action.angle_deg))
    if isinstance(action, (GraspPlace, Place)):
        return PlaceKey(action.kind, action.obj, round(action.place.x_m, 2), round(action.place.y_m, 2))
    if isinstance(action, Move):
        return MoveKey(action.to_pose)
    return TargetGraspKey()


def alone(action: Action, objects) -> tuple[GraspAloneKey, tuple] | None:
    """The grasp of an action as a question about its object alone: (key, objects), or None."""
    if isinstance(action, GraspPlace):
        return GraspAloneKey(action.obj), (objects[action.obj],)
    if isinstance(action, GraspTarget):
        return GraspAloneKey(None), (objects[-1],)
    return None


def rounded_world(objects) -> World:
    """The world an action was found infeasible in, to the centimetre: perception re-estimates
    poses by millimetres between views, and a different arrangement may make it feasible."""
    return tuple((round(p.x_m, 2), round(p.y_m, 2)) for _, p in objects)


def same_world(world: World, other: World, tolerance_m: float = REVISIT_TOLERANCE_M) -> bool:
    return len(world) == len(other) and all(
        abs(a - b) <= tolerance_m + 1e-9 for p, q in zip(world, other) for a, b in zip(p, q)
    )


class FailureMemory:
    """The bans of one run, and the views that make moves pointless, as execution learns them."""

    def __init__(self, n_poses: int, max_bans: int = MAX_BANS) -> None:
        self.n_poses, self.max_bans = n_poses, max_bans
        self._bans: set[Ban] = set()
        self._place_failures: list[tuple[int, int, World, BanKey]] = []
        self._viewed: set[tuple[int, World]] = set()
        self._looked_since_arm: set[int] = set()

    @property
    def bans(self) -> frozenset[Ban]:
        """What execution found infeasible (the grasp planner's exclusions)."""
        return frozenset(self._bans)

    def excluded(self, objects_now=None) -> frozenset[Ban]:
        """The search's exclusions: the bans and the moves back to poses that have seen the objects
        as they stand: estimated alike (within REVISIT_TOLERANCE_M), or, in `objects_now` (the
        world the next plan starts from), seen since the last arm action: an object seen in part
        is estimated centimetres apart from two poses."""
        n = self.n_poses
        out = {Ban(r, MoveKey(to), world) for to, world in self._viewed for r in range(n) if r != to}
        if objects_now is not None:
            now = rounded_world(objects_now)
            out |= {Ban(r, MoveKey(to), now) for to in self._looked_since_arm for r in range(n) if r != to}
        return frozenset(self._bans | out)

    # -- what the views saw ------------------------------------------------------------------------

    def viewed(self, robot_pose: int, objects) -> None:
        """A view from `robot_pose` saw `objects` as they stand."""
        self._viewed.add((robot_pose, rounded_world(objects)))
        self._looked_since_arm.add(robot_pose)

    def arm_moved(self) -> None:
        """An arm action may have moved objects: views before it no longer saw them as they stand."""
        self._looked_since_arm = set()

    def restart_views(self, robot_pose: int, objects) -> None:
        """The search starts again from one view: the others are forgotten."""
        self._viewed = {(robot_pose, rounded_world(objects))}
        self._looked_since_arm = {robot_pose}

    # -- what execution found infeasible ------------------------------------------------------------

    def record_failure(
        self,
        robot_pose: int,
        action: Action,
        objects,
        failed: str,
        fails_alone: Callable[[Action, tuple], bool],
    ) -> bool:
        """Ban an infeasible action; True when the whole grasp of a grasp-and-place is banned (no
        placement of it from here). `failed` names the motion that has no plan ("grasp": the grasp
        itself), or is "closed" when the fingers closed on nothing. `fails_alone(action, objects)`
        says whether the grasp fails with only its object in the shelf."""
        if len(self._bans) >= self.max_bans:
            raise NoPlanFound(
                f"{describe(action)}: no collision-free arm motion, and {self.max_bans} others failed before"
            )
        world = rounded_world(objects)
        # Fingers that close on nothing: the object and the approach alone decide that, not what
        # stands around it (the target's grasp is not given up so: it is re-estimated as the
        # robot approaches it).
        closed = failed == "closed" and isinstance(action, GraspPlace)
        failed = "grasp" if failed == "closed" else failed
        whole = failed == "grasp" and isinstance(action, GraspPlace)
        key = action_key(action)
        if isinstance(action, GraspPlace) and not whole:
            # The grasp holds, but wherever it is put the arm cannot make the rest (a long box
            # turned in the hand): after PLACEMENTS_BEFORE_GRASP_BAN placements, the grasp from
            # here is given up.
            same = {
                k
                for r, obj, seen, k in self._place_failures
                if r == robot_pose and obj == action.obj and same_world(world, seen)
            }
            self._place_failures.append((robot_pose, action.obj, world, key))
            whole = len(same | {key}) >= PLACEMENTS_BEFORE_GRASP_BAN
        self._bans.add(Ban(robot_pose, GraspKey(action.obj) if whole else key, world))
        single = alone(action, objects) if failed == "grasp" else None
        if single is not None:
            # Does the grasp fail with nothing else in the shelf (a board, the reach)? Then no
            # rearrangement of the others helps while the object stands where it stands.
            alone_key, objs = single
            only = GraspPlace(0, action.place) if isinstance(action, GraspPlace) else action
            if closed or fails_alone(only, objs):
                self._bans.add(Ban(robot_pose, alone_key, rounded_world(objs)))
        return whole


class ExcludingTimes:
    """An ActionTimer without the banned actions, removed lazily (a removed edge is an infeasible
    motion, not an error); every other question goes to the planner's timer."""

    lazy = True

    def __init__(self, inner, bans: Iterable[Ban]) -> None:
        self.inner = inner
        self.worlds: dict[tuple[int, BanKey], list[World]] = {}
        for b in frozenset(bans):
            self.worlds.setdefault((b.robot_pose, b.key), []).append(b.world)

    def time_s(self, robot_pose, action, objects=(), hidden=()):
        world = rounded_world(objects)
        if self._near(robot_pose, action_key(action), world):
            return None
        if isinstance(action, GraspPlace) and self._near(robot_pose, GraspKey(action.obj), world):
            return None  # the object cannot be grasped from here, wherever it would go
        single = alone(action, objects)
        if single is not None and self._near(robot_pose, single[0], rounded_world(single[1])):
            return None  # nor, standing where it stands, whatever else is around it
        return self.inner.time_s(robot_pose, action, objects, hidden)

    def _near(self, robot_pose: int, key: BanKey, world: World) -> bool:
        tolerance_m = REVISIT_TOLERANCE_M if isinstance(key, _TOLERANT) else ROUNDING_TOLERANCE_M
        return any(same_world(world, seen, tolerance_m) for seen in self.worlds.get((robot_pose, key), ()))

    def lower_bound_s(self, robot_pose, action, objects):
        return self.inner.lower_bound_s(robot_pose, action, objects)

    def min_manipulation_s(self):
        return self.inner.min_manipulation_s()

    def min_action_s(self):
        return self.inner.min_action_s()

    def manipulation_lower_bound_s(self, robot_pose, shape, pose):
        return self.inner.manipulation_lower_bound_s(robot_pose, shape, pose)

    def motions(self, robot_pose, action, objects, hidden=()):
        return self.inner.motions(robot_pose, action, objects, hidden)

    @property
    def motion_plans(self) -> int:
        return self.inner.motion_plans


# -- JSON (plan requests and recordings: [robot pose, key, world]) -------------------------------


def _key_to_json(key: BanKey) -> list:
    if isinstance(key, MoveKey):
        return ["move", key.to_pose]
    if isinstance(key, PushKey):
        return ["push", key.obj, key.direction, key.angle_deg]
    if isinstance(key, PlaceKey):
        return [key.kind, key.obj, key.x_m, key.y_m]
    if isinstance(key, GraspKey):
        return ["grasp", key.obj]
    if isinstance(key, GraspAloneKey):
        return ["grasp alone", "target" if key.obj is None else key.obj]
    return [GraspTarget.kind]


def _key_from_json(item: list) -> BanKey:
    tag, *rest = item
    if tag == "move":
        return MoveKey(*rest)
    if tag == "push":
        return PushKey(*rest)
    if tag in (GraspPlace.kind, Place.kind):
        return PlaceKey(tag, *rest)
    if tag == "grasp":
        return GraspKey(*rest)
    if tag == "grasp alone":
        return GraspAloneKey(None if rest[0] == "target" else rest[0])
    if tag == GraspTarget.kind:
        return TargetGraspKey()
    raise ValueError(f"unknown ban {item!r}")


def bans_to_json(bans: Iterable[Ban]) -> list:
    items = ([b.robot_pose, _key_to_json(b.key), [list(p) for p in b.world]] for b in bans)
    return sorted(items, key=json.dumps)


def bans_from_json(items: list) -> frozenset[Ban]:
    """The inverse of `bans_to_json`; ValueError naming an item it cannot read."""
    out = set()
    for item in items:
        try:
            r, key, world = item
            out.add(Ban(int(r), _key_from_json(key), tuple((float(x), float(y)) for x, y in world)))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"ban {item!r} is not [robot pose, key, world] ({exc})") from None
    return frozenset(out)
