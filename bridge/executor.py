"""One planned action on the robot, through the driver's commands (spec/zenoh.md): the base
driven along a planned path, the arm along its motion plans, the gripper opened and closed.

Every arm path is checked again with coal against the current world model before it is sent;
what happened comes back as an `Outcome`, and the runtime decides what it means for the plan.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from bridge.driver_client import DriverClient
from bridge.schema import Keys, waypoint
from motion.arm import segment_time_s
from motion.base import plan_base_path
from motion.timing import MotionTimes
from tamp.actions import GraspPlace, GraspTarget, Move, Place, PushAside, describe
from tamp.errors import DriverError, NoPlanFound
from tamp.geometry import Pose2
from tamp.plan import PlanStep
from tamp.robot_file import RobotSpec
from tamp.world import Workspace

BASE_TIMEOUT_S = 60.0
"""How long the driver may take for a base path, s."""
CORRECTION_TIMEOUT_S = 30.0
"""How long the driver may take to drive a relocalised error out, s."""


class Result(enum.Enum):
    MOVED = "moved"
    """The base drove to the step's candidate pose."""
    DONE = "done"
    """The arm action was made as planned."""
    HOLDING = "holding"
    """The target's grasp closed on it."""
    NO_MOTION = "no motion"
    """The motion layer has no collision-free plan for it in the perceived world: nothing was sent."""
    CLOSED_ON_NOTHING = "closed on nothing"
    """The fingers closed on nothing; the arm went back the way it came and opened."""


@dataclass(frozen=True)
class Outcome:
    """What one action did."""

    result: Result
    predicted: tuple | None = None
    """MOVED, DONE: the objects (shape, pose) after it as the plan predicts them (None for the target's
    grasp); the runtime then checks them against what it sees."""
    failed: str | None = None
    """NO_MOTION: the motion that has no plan ("grasp": the grasp itself); CLOSED_ON_NOTHING: "closed"."""


def first_infeasible(steps: tuple[PlanStep, ...], timer: MotionTimes) -> tuple[PlanStep, str] | None:
    """The first of a plan's arm actions after its first, up to its next move, that has no motion
    plan in the world the plan predicts for it, and the motion that fails; None when all have.
    The first action is checked when it is executed."""
    for step in steps[1:]:
        if isinstance(step.action, Move):
            return None
        _, failed = timer.arm_plan(step.robot_pose, step.action, step.objects, hidden=step.hidden)
        if failed is not None:
            return step, failed
    return None


def predicted_after(step: PlanStep) -> tuple:
    """The objects after an arm action, as the plan predicts them."""
    predicted = list(step.objects)
    a = step.action
    if isinstance(a, (GraspPlace, Place)):
        predicted[a.obj] = (step.objects[a.obj][0], a.place)
    elif isinstance(a, PushAside):
        predicted[a.obj] = (step.objects[a.obj][0], a.to)
    return tuple(predicted)


class Executor:
    """Sends one action's commands to the driver and waits for each to finish."""

    def __init__(self, client: DriverClient, keys: Keys, robot: RobotSpec, seed: int) -> None:
        self.client, self.keys, self.robot, self.seed = client, keys, robot, seed

    def drive(self, start_odom: Pose2, goal_odom: Pose2, workspace: Workspace, base_limits) -> None:
        """The base from where odometry has it to a goal in odometry's frame, along a planned path."""
        path = plan_base_path(start_odom, goal_odom, workspace, base_limits, self.seed)
        if path is None:
            raise NoPlanFound(f"no base path to {goal_odom}")
        self.client.command(
            self.keys.base_goto,
            {"path": [waypoint(p.x_m, p.y_m, p.yaw_deg) for p in path[1:] or path], "timeout_s": BASE_TIMEOUT_S},
        )

    def nudge(self, goal_odom: Pose2) -> None:
        """The base straight to a goal millimetres away (a relocalised error driven out)."""
        self.client.command(
            self.keys.base_goto,
            {"path": [waypoint(goal_odom.x_m, goal_odom.y_m, goal_odom.yaw_deg)], "timeout_s": CORRECTION_TIMEOUT_S},
        )

    def arm_action(self, step: PlanStep, timer: MotionTimes) -> Outcome:
        """A grasp-and-place, place, push or the target's grasp, planned by `timer` (the motion
        layer for the base where it stands) with its arm kept out of `step.hidden`."""
        action, objects = step.action, step.objects
        paths, failed = timer.arm_plan(step.robot_pose, action, objects, hidden=step.hidden)
        if paths is None:
            return Outcome(Result.NO_MOTION, failed=failed)
        g = self.robot.gripper
        # Open as far as the motion plan assumed (pre-shaped to the object), not wider: wider
        # fingers would sweep space the plan never checked.
        open_w = min(g.spread_max_m, timer.finger_gap_m(step.robot_pose, action, objects) or g.spread_max_m)
        if isinstance(action, PushAside):
            self.gripper(0.0)
        elif not isinstance(action, Place):
            self.gripper(open_w)
        holding = False
        for k, (name, path, world) in enumerate(paths):
            # Re-checked with coal before it is sent (at the resolution the motion layer verified it).
            if not all(world.segment_free(a, b, timer.verify_step_rad) for a, b in zip(path[:-1], path[1:])):
                raise NoPlanFound(f"{describe(action)}: {name} collides with the current world model; not sent")
            self.arm(path, timer.arm_limits, f"{describe(action)}: {name}")
            if name == "approach" and isinstance(action, (GraspPlace, GraspTarget)):
                holding = self.gripper(0.0)
                if not holding:
                    self.arm(
                        path[::-1], timer.arm_limits, f"{describe(action)}: back out, the fingers closed on nothing"
                    )
                    self.gripper(open_w)
                    return Outcome(Result.CLOSED_ON_NOTHING, failed="closed")
            if name == "lower":
                # as wide as the way out was planned for (`MotionTimes.arm_plan`)
                after = paths[k + 1][2].finger_gap_m if k + 1 < len(paths) else None
                self.gripper(open_w if after is None else min(g.spread_max_m, after))
        if isinstance(action, PushAside):
            self.gripper(open_w)
        if isinstance(action, GraspTarget):
            return Outcome(Result.HOLDING if holding else Result.DONE)
        return Outcome(Result.DONE, predicted=predicted_after(step))

    def arm(self, path: list[np.ndarray], arm_limits, motion: str = "") -> None:
        """Send a joint path, timed at the arm's limits; `motion` names it for the driver's logs."""
        t, points = 0.0, [{"q": [float(v) for v in path[0]], "t": 0.0}]
        for a, b in zip(path[:-1], path[1:]):
            t += segment_time_s(a, b, arm_limits)
            points.append({"q": [float(v) for v in b], "t": t})
        self.client.command(
            self.keys.arm_execute,
            {"joint_names": list(self.robot.arm.joints), "points": points, "timeout_s": t + 30.0, "motion": motion},
        )

    def gripper(self, width_m: float) -> bool:
        """Open or close to `width_m`; whether the driver says it holds something."""
        return bool(self.client.command(self.keys.gripper, {"width_m": width_m, "effort": 1.0}).get("holding"))

    def check_arm_home(self, after: int) -> None:
        """A resumed run starts with the arm at home; anything else needs an operator."""
        q = self.client.fresh_joints(after, 5.0)
        if q is None:
            raise DriverError("the driver is back but publishes no joint states")
        home = dict(zip(self.robot.arm.joints, np.radians(self.robot.arm.home_deg)))
        off = max(abs(q.get(j, np.inf) - v) for j, v in home.items())
        if off > math.radians(2.0):
            raise DriverError(
                f"the driver is back with the arm {math.degrees(off):.0f} deg from home: bring it home, then start "
                "again"
            )

    def stop(self, reason: str) -> None:
        self.client.command(self.keys.stop, {"reason": reason[:200]}, timeout_s=2.0)
