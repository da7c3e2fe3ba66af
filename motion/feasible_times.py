"""The thesis's fixed action times on motion-feasible edges (`FeasibleFixedTimes`), or on all but
those a motion layer has refused (`WithoutRefused`), and whether a scene's target can be grasped at
all once the shelf is cleared (`graspable_when_cleared`, the re-placement rule of thesis 5.3)."""

from __future__ import annotations

from motion.timing import MotionTimes, Objects
from tamp.actions import Action, FixedTimes, GraspTarget
from tamp.geometry import Pose2, Shape
from tamp.problem import build_problem


class FeasibleFixedTimes:
    """The thesis's fixed times on edges whose motions are feasible.

    The search ranks plans as with fixed times; an edge whose motion plan fails is removed when
    it is about to be expanded (lazy, like `MotionTimes`). What the runtime plans with: no plan
    step it cannot execute, at the speed of fixed-time planning.
    """

    lazy = True

    def __init__(self, fixed: FixedTimes, motion: MotionTimes) -> None:
        self.fixed, self.motion = fixed, motion

    @property
    def motion_plans(self) -> int:
        return self.motion.motion_plans

    def time_s(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()) -> float | None:
        return (
            None
            if self.motion.evaluate(robot_pose, action, objects, hidden) is None
            else self.fixed.time_s(robot_pose, action, objects)
        )

    def lower_bound_s(self, robot_pose: int, action: Action, objects: Objects) -> float:
        return self.fixed.lower_bound_s(robot_pose, action, objects)

    def motions(
        self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()
    ) -> tuple[tuple[str, float], ...]:
        return self.motion.motions(robot_pose, action, objects, hidden)

    def min_manipulation_s(self) -> float:
        return self.fixed.min_manipulation_s()

    def manipulation_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        return self.fixed.manipulation_lower_bound_s(robot_pose, shape, pose)

    def min_action_s(self) -> float:
        return self.fixed.min_action_s()


class WithoutRefused:
    """A planner's timer without the edges a motion layer has already found infeasible (asked of
    it, nothing planned here): what a plan checked after it is made learns from the checks of the
    plans before it (`bridge.planning_call.plan_grasp_checked`)."""

    lazy = True

    def __init__(self, inner, motion: MotionTimes) -> None:
        self.inner, self.motion = inner, motion

    @property
    def motion_plans(self) -> int:
        return self.inner.motion_plans

    def time_s(self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()) -> float | None:
        if self.motion.refused(robot_pose, action, objects, hidden):
            return None
        return self.inner.time_s(robot_pose, action, objects, hidden)

    def lower_bound_s(self, robot_pose: int, action: Action, objects: Objects) -> float:
        return self.inner.lower_bound_s(robot_pose, action, objects)

    def motions(
        self, robot_pose: int, action: Action, objects: Objects, hidden: Objects = ()
    ) -> tuple[tuple[str, float], ...]:
        return self.inner.motions(robot_pose, action, objects, hidden)

    def min_manipulation_s(self) -> float:
        return self.inner.min_manipulation_s()

    def manipulation_lower_bound_s(self, robot_pose: int, shape: Shape, pose: Pose2) -> float:
        return self.inner.manipulation_lower_bound_s(robot_pose, shape, pose)

    def min_action_s(self) -> float:
        return self.inner.min_action_s()


def graspable_when_cleared(scene, seed: int = 0) -> bool:
    """Whether the arm has a collision-free grasp motion to the scene's true target from some
    robot pose candidate with every other object gone (the shelf's boards stay)."""
    poses = build_problem(scene).robot_poses.poses
    timer = MotionTimes.from_spec(scene.robot, poses, scene.workspace, seed)
    target = ((scene.target.shape, scene.target.pose),)
    return any(timer.evaluate(r, GraspTarget(), target) is not None for r in range(len(poses)))
