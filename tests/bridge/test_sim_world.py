"""The simulated robot's physics against the motion layer's own plans: a grasp-and-place lands
the object where the plan put it, a push carries it along the arc, base drift is unseen by odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge.sim_world import NO_NOISE, ExecutionNoise, SimWorld
from motion.robot import RobotModel
from motion.timing import MotionTimes
from tamp.actions import CorridorReach, GraspPlace
from tamp.geometry import Pose2
from tamp.manipulation import ArmGeometry
from tamp.planner import fixed_times
from tamp.problem import build_problem
from tamp.search_planner import ObjectSearch, SearchOptions
from tamp.world import load_scene
from tests.conftest import ROOT


def _setup(name: str, noise=NO_NOISE):
    scene = load_scene(ROOT / "configs/scenes" / f"{name}.yaml")
    problem = build_problem(scene)
    world = SimWorld(scene, RobotModel(scene.robot.urdf_path, scene.robot.arm.joints), np.random.default_rng(0), noise,
                     start=problem.robot_poses.poses[problem.robot_poses.start])
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, 0)
    arm = ArmGeometry.from_spec(scene.robot)
    search = ObjectSearch(problem, fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses), arm, SearchOptions())
    return scene, problem, world, timer, search


def _run(world, timer, robot_pose, action, objects, open_w, closed_w):
    """Execute an arm action's planned paths with the runtime's gripper sequence."""
    paths = timer.arm_paths(robot_pose, action, objects)
    assert paths is not None
    world.gripper(closed_w if action.kind == "push_aside" else open_w)
    held = False
    for name, path, _ in paths:
        t, pts = 0.0, []
        for q in path:
            pts.append((list(q), t))
            t += 0.1
        world.execute(pts)
        if name == "approach" and action.kind == "grasp_place":
            world.gripper(closed_w)
            held = world.held is not None
        if name == "lower":
            world.gripper(open_w)
    if action.kind == "push_aside":
        world.gripper(open_w)
    return held


def test_a_grasp_and_place_lands_the_object_where_the_plan_puts_it():
    scene, problem, world, timer, search = _setup("a")
    start = search.start()
    objects = tuple(search.objects(start.poses))
    action = next(a for a, _ in search.actions(start) if isinstance(a, GraspPlace) and timer.evaluate(start.robot_pose, a, objects) is not None)
    oid = scene.objects[action.obj].id
    assert _run(world, timer, start.robot_pose, action, objects, scene.robot.gripper.spread_max_m, 0.0)
    x, y = world.objects[oid][1].x_m, world.objects[oid][1].y_m
    assert math.hypot(x - action.place.x_m, y - action.place.y_m) < 0.005
    assert world.held is None
    others = [o.id for o in scene.objects if o.id != oid]
    assert all(world.objects[o][1] == next(s.pose for s in scene.objects if s.id == o) for o in others)  # nothing else moved


def test_a_push_carries_the_object_along_the_arc():
    scene, problem, world, timer, search = _setup("g")
    box = next(o for o in scene.objects if o.id == "box")
    # Only the box, at pose 0: a push there is motion-feasible (the bottles would block it).
    world.objects = {"box": (box.shape, box.pose), "target": world.objects["target"]}
    objects = ((box.shape, box.pose),)
    robot_pose = 0
    world.base = world.odom = problem.robot_poses.poses[robot_pose]
    pushes = search.pushes(robot_pose, [box.shape], [box.pose], 0, np.zeros(scene.workspace.shape[:2], dtype=bool))
    push = next(p for p in pushes if timer.evaluate(robot_pose, p, objects) is not None)
    _run(world, timer, robot_pose, push, objects, scene.robot.gripper.spread_max_m, 0.0)
    end = world.objects["box"][1]
    moved = math.hypot(end.x_m - box.pose.x_m, end.y_m - box.pose.y_m)
    predicted = math.hypot(push.to.x_m - box.pose.x_m, push.to.y_m - box.pose.y_m)
    assert moved > 0.5 * predicted  # carried, in the push's direction
    assert (end.y_m - box.pose.y_m) * (push.to.y_m - box.pose.y_m) > 0
    assert math.hypot(end.x_m - push.to.x_m, end.y_m - push.to.y_m) < 0.03


def test_base_drift_is_unseen_by_odometry():
    scene, problem, world, *_ = _setup("a", ExecutionNoise(base_sigma_m=0.01, base_sigma_deg=1.0, place_sigma_m=0.0, sensor=None))
    goal = problem.robot_poses.poses[0]
    world.goto([(goal.x_m, goal.y_m, goal.yaw_rad)])
    assert world.odom == Pose2(goal.x_m, goal.y_m, goal.yaw_deg) or math.hypot(world.odom.x_m - goal.x_m, world.odom.y_m - goal.y_m) < 1e-6
    assert math.hypot(world.base.x_m - goal.x_m, world.base.y_m - goal.y_m) > 1e-4
