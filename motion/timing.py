"""Action times from real motion plans (`MotionTimes`), behind tamp's `ActionTimer` protocol.

Each action is a script of motions (thesis 3.4): for a grasp-and-place, the arm goes from
home to a pre-grasp pose in front of the shelf (OMPL), approaches horizontally (a checked
straight joint segment), closes, retreats with the object, is observed, moves to the
pre-place pose (OMPL, object attached), approaches, opens, retreats and goes home. Its time
is the sum of the motions' durations plus the configured overheads (relocalisation before
the arm moves, gripper, observation, settling).

The lower bound replaces every motion by a straight joint move at the speed limits, with
the same overheads: a real path through waypoints is never faster. Real plans are cached
by the geometric question (robot pose, action, object poses and the still-possible target
poses for an arm action; the two poses for a base move) and seeded from it, so the same
question always gets the same answer.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from motion.approach import Approaches
from motion.arm import JointLimits, path_time_s, plan_joint_path, segment_time_s
from motion.base import BaseLimits, path_duration_s, plan_base_path, straight_path_free
from motion.base import lower_bound_s as base_lower_bound_s
from motion.collision import CollisionWorld
from motion.robot import RobotModel, horizontal_ik
from motion.scripts import Objects, action_script, moved_object
from motion.worlds import MotionWorlds
from tamp.actions import Action, GraspPlace, GraspTarget, Move, Place, PushAside
from tamp.footprint_distance import footprints_overlap
from tamp.geometry import Pose2, Shape
from tamp.manipulation import ArmGeometry
from tamp.robot_file import RobotSpec
from tamp.visibility import T_world_base
from tamp.world import Workspace


@dataclass(frozen=True)
class Overheads:
    observe_s: float
    relocalize_s: float
    gripper_s: float
    settle_s: float


@dataclass(frozen=True)
class MotionTime:
    """One evaluated action: its total time and the motions it is made of."""

    time_s: float
    motions_s: tuple[tuple[str, float], ...]


GRASP_MOTIONS = ("home to pre-grasp", "approach", "lift", "retreat with object")
"""The motions that reach, close on and lift an object: when one fails, no placement helps."""


BOUND_CACHE_ENTRIES = 200_000
"""Most action lower bounds kept (a memory guard: the cache is emptied past it)."""


class MotionTimes:
    """Motion-planned action times with admissible lower bounds and a cache."""

    lazy = True

    def __init__(
        self,
        robot: RobotModel,
        robot_poses: Sequence[Pose2],
        workspace: Workspace,
        arm_limits: JointLimits,
        base_limits: BaseLimits,
        overheads: Overheads,
        home_rad: Sequence[float],
        grasp_height_fraction: float,
        max_grasp_height_m: float,
        approach_offset_m: float,
        clearance_m: float,
        planner: str = "RRTConnect",
        plan_timeout_s: float = 1.0,
        check_step_rad: float = math.radians(1.0),
        seed: int = 0,
        lift_m: float = 0.02,
        spread_max_m: float = 0.11,
        hand: ArmGeometry | None = None,
        held_clearance_m: float | None = None,
        held_prism_clearance_m: float | None = None,
    ) -> None:
        self.robot = robot
        self.robot_poses = tuple(robot_poses)
        self.workspace = workspace
        self.arm_limits = arm_limits
        self.base_limits = base_limits
        self.overheads = overheads
        self.home = np.asarray(home_rad, dtype=float)
        self.grasp_height_fraction = grasp_height_fraction
        self.max_grasp_height_m = max_grasp_height_m
        self.approach_offset_m = approach_offset_m
        self.clearance_m = clearance_m
        self.held_clearance_m = clearance_m if held_clearance_m is None else held_clearance_m
        """A held object's margin from the boards and other objects, m: in the hand it strays from
        where the collision model carries it (benchmarks/held_in_physics.py)."""
        self.planner = planner
        self.plan_timeout_s = plan_timeout_s
        self.check_step_rad = check_step_rad
        self.verify_step_rad = check_step_rad / 2
        """Every returned path is free at this resolution: the runtime's re-check before sending."""
        self.seed = seed
        self.lift_m = lift_m
        self.spread_max_m = spread_max_m
        self.hand = hand
        """The gripper's geometry as the planner models it: grasps stop and pushes start where it says."""
        self._min_pre_s: float | None = None
        self._manip_bounds: dict[tuple, float] = {}
        self._bounds: dict[tuple, float] = {}
        self._cache: dict[tuple, MotionTime | None] = {}
        self.worlds = MotionWorlds(
            robot, self.robot_poses, workspace, clearance_m, self.held_clearance_m, held_prism_clearance_m
        )
        self.approaches = Approaches(
            robot,
            self.robot_poses,
            workspace,
            hand,
            grasp_height_fraction,
            max_grasp_height_m,
            approach_offset_m,
            clearance_m,
        )
        self.motion_plans = 0
        """Actions evaluated with real motion plans (cache misses)."""

    @classmethod
    def from_spec(
        cls,
        spec: RobotSpec,
        robot_poses: Sequence[Pose2],
        workspace: Workspace,
        seed: int = 0,
        extra_clearance_m: float = 0.0,
    ) -> MotionTimes:
        """Unpack the robot file into the plain values the constructor takes; `extra_clearance_m`
        is kept beyond the robot file's clearance (a planner's margin over execution's)."""
        robot = RobotModel(spec.urdf_path, spec.arm.joints)
        kin = robot.kinematics
        m, spread = spec.motion, spec.gripper
        return cls(
            robot,
            robot_poses,
            workspace,
            JointLimits(
                kin.lower_rad,
                kin.upper_rad,
                tuple(math.radians(v) for v in spec.arm.max_joint_speed_deg_s),
                tuple(math.radians(v) for v in spec.arm.max_joint_accel_deg_s2),
            ),
            BaseLimits(
                spec.base.max_linear_speed_m_s,
                spec.base.max_linear_accel_m_s2,
                math.radians(spec.base.max_angular_speed_deg_s),
                math.radians(spec.base.max_angular_accel_deg_s2),
                spec.base.footprint_radius_m,
            ),
            Overheads(m.observe_s, m.relocalize_s, m.gripper_s, m.settle_s),
            tuple(math.radians(v) for v in spec.arm.home_deg),
            spec.gripper.grasp_height_fraction,
            spec.gripper.max_grasp_height_m,
            m.approach_offset_m,
            m.collision_clearance_m + extra_clearance_m,
            m.planner,
            m.plan_timeout_s,
            math.radians(m.check_step_deg),
            seed,
            m.lift_m,
            spread.spread_max_m,
            ArmGeometry.from_spec(spec),
            None if m.held_clearance_m is None else m.held_clearance_m + extra_clearance_m,
            None if m.held_prism_clearance_m is None else m.held_prism_clearance_m + extra_clearance_m,
        )

    # -- the ActionTimer protocol --------------------------------------------------------------

    def lower_bound_s(self, robot_pose: int, action: Action, objects: Objects) -> float:
        # The bound's joint targets are the manipulated object's and its destination's alone: the
        # other objects are only obstacles, which straight-line times do not see.
        key = (
            (robot_pose, action)
            if isinstance(action, Move)
            else (robot_pose, action, tuple(objects)[moved_object(action, objects)])
        )
        hit = self._bounds.get(key)
        if hit is None:
            if len(self._bounds) > BOUND_CACHE_ENTRIES:
                self._bounds.clear()
            hit = self._bounds[key] = self._lower_bound_of(robot_pose, action, objects)
        return hit

    def _lower_bound_of(self, robot_pose: int, action: Action, objects: Objects) -> float:
        if isinstance(action, Move):
            a, b = self.robot_poses[robot_pose], self.robot_poses[action.to_pose]
            if straight_path_free(a, b, self.workspace, self.base_limits):
                # the base path planner drives straight where it can: the bound is the time
                return path_duration_s([a, b], self.base_limits) + self.overheads.observe_s
            return base_lower_bound_s(a, b, self.base_limits) + self.overheads.observe_s
        script = self._script(robot_pose, action, objects)
        if script is None:
            return 0.0
        return sum(segment_time_s(a, b, self.arm_limits) for _, a, b, _, _ in script) + self._overheads(
            action, len(script)
        )

    def time_s(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()) -> float | None:
        result = self.evaluate(robot_pose, action, objects, hidden)
        return None if result is None else result.time_s

    def min_manipulation_s(self) -> float:
        """Every arm action goes home -> a pre-grasp in front of the shelf -> ... -> home, with at
        least four motions, a relocalisation and one gripper motion or observation."""
        o = self.overheads
        return 2 * self._min_pre_grasp_s() + o.relocalize_s + 4 * o.settle_s + min(o.gripper_s, o.observe_s)

    def min_action_s(self) -> float:
        n = len(self.robot_poses)
        moves = [self.lower_bound_s(a, Move(b), ()) for a in range(n) for b in range(n) if a != b]
        return min([self.min_manipulation_s()] + moves)

    def manipulation_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        """The least time of any grasp-and-place or push of this object from a robot pose.

        A grasp-and-place makes nine motions, whose overheads are known, and its first four are
        this object's own (home -> pre-grasp -> grasp -> lifted -> back out), straight-line times
        of fixed joint targets; wherever it is put, the last goes from a pre-place to home, at least
        the least pre-grasp move. A push (a large object's other way) makes six motions, two of
        them from and to home."""
        key = (robot_pose, shape, pose)
        hit = self._manip_bounds.get(key)
        if hit is None:
            general = self.min_manipulation_s()
            min_pre = self._min_pre_grasp_s()
            pushable = self.hand is None or self.hand.is_large(shape)
            push = self._push_lower_bound_s(robot_pose, shape, pose) if pushable else math.inf
            grasp_place = math.inf
            pre, grasp = self.approaches.approach(robot_pose, shape, pose)
            pre_up, grasp_up = self.approaches.approach(robot_pose, shape, pose, self.lift_m)
            fits = 2 * shape.bounding_radius_m <= self.spread_max_m
            fits = fits and self.approaches.grasp_holds(robot_pose, shape, pose)
            if fits and all(q is not None for q in (pre, grasp, pre_up, grasp_up)):
                own = sum(
                    segment_time_s(a, b, self.arm_limits)
                    for a, b in ((self.home, pre), (pre, grasp), (grasp, grasp_up), (grasp_up, pre_up))
                )
                grasp_place = own + min_pre + self._overheads(GraspPlace(0, pose), 9)
            least = min(grasp_place, push)
            # neither from here: the search never asks, and the least over robot poses stays finite
            hit = max(general, least) if math.isfinite(least) else general
            self._manip_bounds[key] = hit
        return hit

    def _push_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        """A push's six motions: home -> beside the object -> at its side -> across the gap to it,
        its own fixed joint targets, then the arc and the way back, the last at least the least
        pre-grasp move; inf when neither side can be reached."""
        best = math.inf
        for direction in (1, -1):
            side = self.approaches.push_side(robot_pose, shape, pose, direction)
            if side is None:
                continue
            pre, contact, gap_rad = side
            touch = contact.copy()
            touch[0] += direction * gap_rad
            own = sum(
                segment_time_s(a, b, self.arm_limits) for a, b in ((self.home, pre), (pre, contact), (contact, touch))
            )
            best = min(best, own + self._min_pre_grasp_s() + self._overheads(PushAside(0, direction, 0.0, pose), 6))
        return best

    def _min_pre_grasp_s(self) -> float:
        """A lower bound on home -> any pre-grasp: the least straight-move time over a 1 cm grid of
        the stand-off plane, less the most a 1 cm step can change it."""
        if self._min_pre_s is None:
            ws = self.workspace
            x = ws.min_m[0] - self.approach_offset_m
            best = math.inf
            for r in range(len(self.robot_poses)):
                T_base_world = np.linalg.inv(T_world_base(self.robot_poses[r]))
                for y in np.arange(ws.min_m[1] - 0.1, ws.max_m[1] + 0.1, 0.01):
                    for z in np.arange(ws.min_m[2], ws.min_m[2] + self.max_grasp_height_m + self.lift_m + 0.01, 0.01):
                        q = horizontal_ik(self.robot.kinematics, (T_base_world @ np.array([x, y, z, 1.0]))[:3])
                        if q is not None:
                            best = min(best, segment_time_s(self.home, q, self.arm_limits))
            # 1 cm moves the joints by at most 0.01 / 0.3 rad (the shortest reach), at most this much time.
            slack = max(0.01 / 0.3 / v for v in self.arm_limits.max_speed_rad_s) + 0.05
            self._min_pre_s = max(0.0, best - slack) if math.isfinite(best) else 0.0
        return self._min_pre_s

    def motions(
        self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()
    ) -> tuple[tuple[str, float], ...]:
        """The motions and their durations of an evaluated action."""
        result = self.evaluate(robot_pose, action, objects, hidden)
        return () if result is None else result.motions_s

    # -- evaluation ----------------------------------------------------------------------------

    def evaluate(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()) -> MotionTime | None:
        """The action's motion-planned time, or None when some motion of it is infeasible; the
        arm keeps out of `hidden` (where the target may still stand)."""
        hidden = tuple(hidden)
        key = _question(robot_pose, action, objects, hidden)
        if key in self._cache:
            return self._cache[key]
        self.motion_plans += 1
        seed = self._seed_of(key)
        if isinstance(action, Move):
            a, b = self.robot_poses[robot_pose], self.robot_poses[action.to_pose]
            path = plan_base_path(a, b, self.workspace, self.base_limits, seed, self.plan_timeout_s)
            result = (
                None
                if path is None
                else MotionTime(
                    path_duration_s(path, self.base_limits) + self.overheads.observe_s,
                    (("base", path_duration_s(path, self.base_limits)),),
                )
            )
        else:
            result = self._evaluate_arm(robot_pose, action, objects, seed, hidden)
        self._cache[key] = result
        return result

    def refused(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()) -> bool:
        """Whether `evaluate` was asked this question and found some motion of it infeasible
        (nothing is planned here)."""
        key = _question(robot_pose, action, objects, hidden)
        return key in self._cache and self._cache[key] is None

    def _evaluate_arm(
        self, robot_pose: int, action: Action, objects: Objects, seed: int, hidden: Objects = ()
    ) -> MotionTime | None:
        # Timing keeps no paths: its worlds are the pooled ones, moved to each arrangement.
        paths = self._arm_plan(robot_pose, action, objects, seed, hidden, pooled=True)[0]
        if paths is None:
            return None
        motions = [(name, path_time_s(path, self.arm_limits)) for name, path, _ in paths]
        total = sum(t for _, t in motions) + self._overheads(action, len(paths))
        return MotionTime(total, tuple(motions))

    def arm_paths(
        self, robot_pose: int, action: Action, objects: Objects, seed: int | None = None, hidden: Objects = ()
    ) -> list[tuple[str, list[np.ndarray], CollisionWorld]] | None:
        """The collision-free joint paths of an arm action, named as in the plan's motions, each
        with the collision world it was planned in (the runtime re-checks and executes them);
        None when a motion is infeasible."""
        return self.arm_plan(robot_pose, action, objects, seed, hidden)[0]

    def arm_plan(
        self, robot_pose: int, action: Action, objects: Objects, seed: int | None = None, hidden: Objects = ()
    ) -> tuple[list | None, str | None]:
        """`arm_paths`, and when they are None which part failed: "grasp" (reaching, closing on or
        lifting the object: no placement can help) or "rest" (placing, pushing, going home)."""
        return self._arm_plan(robot_pose, action, objects, seed, hidden, pooled=False)

    def _arm_plan(
        self, robot_pose: int, action: Action, objects: Objects, seed: int | None, hidden: Objects, pooled: bool
    ) -> tuple[list | None, str | None]:
        objects, hidden = tuple(objects), tuple(hidden)
        if seed is None:
            seed = self._seed_of((robot_pose, action, objects) + ((hidden,) if hidden else ()))
        script = self._script(robot_pose, action, objects)
        if script is None:
            return None, self._ik_failure(robot_pose, action, objects)
        # A push is made with the gripper closed (the runtime closes it first): the hand the
        # planner's push contact is computed for.
        gap = 0.0 if isinstance(action, PushAside) else self.finger_gap_m(robot_pose, action, objects)
        released = next((k + 1 for k, s in enumerate(script) if s[0] == "lower"), len(script))
        out, failed = self._segments(robot_pose, action, objects, hidden, script, 0, released, gap, seed, pooled)
        if out is None or released == len(script):
            return out, failed
        # A bottle set down leans a few degrees as the fingers let go (MuJoCo): fingers opened
        # only just past it catch it on the way out and tip it over. They open as wide as they
        # can where the way out is clear for that, else as far as they were.
        for release_gap in self._release_gaps(gap):
            rest, failed = self._segments(
                robot_pose, action, objects, hidden, script, released, len(script), release_gap, seed, pooled
            )
            if rest is not None:
                return out + rest, None
        return None, failed

    def _release_gaps(self, gap: float | None) -> tuple[float | None, ...]:
        """The finger gaps a placement may let go of its object with, widest first."""
        return (gap,) if gap is None or gap >= self.spread_max_m else (self.spread_max_m, gap)

    def _segments(
        self,
        robot_pose: int,
        action: Action,
        objects: Objects,
        hidden: Objects,
        script: list,
        first: int,
        stop: int,
        gap: float | None,
        seed: int,
        pooled: bool,
    ) -> tuple[list | None, str | None]:
        """Motions `first` to `stop` of an action's script, the fingers opened `gap` apart: each
        (name, path, world), or None and the part that failed."""
        out = []
        for k in range(first, stop):
            name, q_a, q_b, world_key, free_space = script[k]
            keep_out = (
                self._turned_clear(robot_pose, action, objects, hidden)
                if hidden and name == "retreat with object"
                else hidden
            )
            world = self.worlds.world(
                robot_pose, *world_key, finger_gap_m=gap, keep_out=keep_out, pooled=pooled, carry=free_space
            )
            part = "grasp" if name in GRASP_MOTIONS and not isinstance(action, PushAside) else "rest"
            if free_space:
                path = plan_joint_path(
                    world.check,
                    q_a,
                    q_b,
                    self.arm_limits,
                    seed + k,
                    self.plan_timeout_s,
                    self.planner,
                    self.check_step_rad * 2,
                    self.verify_step_rad,
                )
                if path is None:
                    return None, part
            else:
                if not world.segment_free(q_a, q_b, self.verify_step_rad):
                    return None, part
                path = [q_a, q_b]
            out.append((name, [np.asarray(q, dtype=float) for q in path], world))
        return out, None

    def _turned_clear(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects) -> Objects:
        """The possible target poses a grasped object is drawn back past: not those its own
        footprint covers (the planner's corridor does not count them either)."""
        shape, pose = objects[action.obj]
        return tuple((box, p) for box, p in hidden if not footprints_overlap(shape, pose, box, p))

    def _ik_failure(self, robot_pose: int, action: Action, objects: Objects) -> str:
        if isinstance(action, (PushAside, Place)):
            return "rest"
        shape, pose = objects[len(objects) - 1 if isinstance(action, GraspTarget) else action.obj]
        pre, grasp = self.approaches.approach(robot_pose, shape, pose)
        pre_up, grasp_up = self.approaches.approach(robot_pose, shape, pose, self.lift_m)
        if any(q is None for q in (pre, grasp, pre_up, grasp_up)):
            return "grasp"
        return "rest" if self.approaches.grasp_holds(robot_pose, shape, pose) else "grasp"

    def _overheads(self, action: Action, n_motions: int) -> float:
        o = self.overheads
        extra = o.relocalize_s + o.settle_s * n_motions
        if isinstance(action, GraspPlace):
            return extra + 2 * o.gripper_s + o.observe_s
        if isinstance(action, Place):
            return extra + o.gripper_s
        if isinstance(action, PushAside):
            return extra + o.observe_s
        return extra + o.gripper_s

    def _script(self, robot_pose: int, action: Action, objects: Objects):
        return action_script(self.approaches, self.home, self.lift_m, robot_pose, action, objects)

    def finger_gap_m(self, robot_pose: int, action: Action, objects: Objects) -> float | None:
        """`Approaches.finger_gap_m`: how far the runtime opens the fingers for this action."""
        return self.approaches.finger_gap_m(robot_pose, action, objects)

    def _seed_of(self, key: tuple) -> int:
        # A stable seed per geometric question (Python's hash() is salted per process).
        digest = hashlib.sha256(repr((self.seed, key)).encode()).digest()
        return int.from_bytes(digest[:4], "little")


def _question(robot_pose: int, action: Action, objects: Objects, hidden: Objects) -> tuple:
    """The geometric question an action's motions answer, the key of their cache: a base motion
    between candidates meets only the shelf, never the objects in it (the footprint stays
    outside), so their poses are not part of it."""
    if isinstance(action, Move):
        return (robot_pose, action)
    hidden = tuple(hidden)
    return (robot_pose, action, tuple(objects)) + ((hidden,) if hidden else ())
