"""The coal-backed ReachChecker: the access classes on hand cases, and a plan made with it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from motion.reach import CoalReach
from motion.timing import MotionTimes
from tamp.actions import BLOCKED, MANIPULABLE, OUT_OF_REACH
from tamp.corridor_reach import CorridorReach
from tamp.geometry import Cylinder, Pose2
from tamp.manipulation import ArmGeometry
from tamp.planner import PlanOptions, plan_scene
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import BUDGET, ROOT, SAFETY_S, first_fast


@pytest.fixture(scope="module")
def scene_and_reach():
    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    problem = build_problem(scene)
    return scene, problem, CoalReach.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)


@dataclass(frozen=True, eq=False)
class Cell:
    """Scene g's cell and the models the tests compare: the floor-grid corridor and the motion layer."""

    scene: object
    poses: tuple
    workspace: object
    arm: ArmGeometry
    corridor: CorridorReach
    timer: MotionTimes
    none: np.ndarray
    """No possible target pose left: an empty floor mask."""


@pytest.fixture(scope="module")
def cell(scene_and_reach):
    scene, problem, _ = scene_and_reach
    poses, ws = problem.robot_poses.poses, scene.workspace
    arm = ArmGeometry.from_spec(scene.robot)
    return Cell(
        scene,
        poses,
        ws,
        arm,
        CorridorReach(ws, arm, poses),
        MotionTimes.from_spec(scene.robot, poses, ws, 0),
        np.zeros(ws.shape[:2], dtype=bool),
    )


def test_coal_access_classes(scene_and_reach):
    scene, _, reach = scene_and_reach
    none = np.zeros(scene.workspace.shape[:2], dtype=bool)
    bottle = Cylinder(0.033, 0.22)
    front, behind, aside = Pose2(0.70, 0.0, 0.0), Pose2(0.86, 0.0, 0.0), Pose2(0.86, 0.17, 0.0)
    assert reach.access(1, bottle, behind, [(bottle, front)], none) == BLOCKED  # the forearm would pass through it
    assert reach.access(1, bottle, aside, [(bottle, front)], none) == MANIPULABLE
    assert reach.access(1, bottle, front, [], none) == MANIPULABLE
    assert reach.blocks(1, bottle, behind, bottle, front) and not reach.blocks(1, bottle, aside, bottle, front)
    hidden = none.copy()
    hidden[5, 27] = True  # a possible target pose's cell at (0.69, 0.0), in the approach
    assert reach.access(1, bottle, behind, [], hidden) == BLOCKED
    # Beyond the arm: no IK solution.
    ws = scene.workspace
    far_ws = type(ws)((0.635, -0.275, 0.93), (1.4, 0.275, 1.27), 0.01)
    far = CoalReach(reach.robot, reach.robot_poses, far_ws, reach.corridor, 0.5, 0.12, 0.05)
    assert far.access(1, bottle, Pose2(1.3, 0.0, 0.0), [], np.zeros(far_ws.shape[:2], dtype=bool)) == OUT_OF_REACH


def test_plan_with_coal_reach_is_valid(scene_and_reach):
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    problem = build_problem(scene)
    reach = CoalReach.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
    plan = plan_scene(
        scene, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=BUDGET), reach=reach, problem=problem
    )
    assert plan.success
    d = plan.to_dict()
    assert sum(a["revealed"] for a in d["search"]["actions"]) == pytest.approx(1.0)


@pytest.mark.parametrize("robot_pose", first_fast([0, 1, 2]))
def test_the_geometric_corridor_admits_no_grasp_the_arm_cannot_make(cell, robot_pose):
    # A bottle to grasp and a neighbour around it on a 1 cm grid: wherever the floor-grid corridor
    # says the bottle can be grasped, the motion layer (IK, coal, the pre-shaped fingers reaching
    # past the grasp point) must make that grasp. The other way round the corridor may be stricter.
    from tamp.actions import GraspTarget
    from tamp.footprint_distance import footprint_distance

    ws, corridor, timer, none = cell.workspace, cell.corridor, cell.timer, cell.none
    bottle, grasped = Cylinder(0.033, 0.22), Pose2(0.74, -0.03, 0.0)
    free = admitted_but_refused = 0
    for dx in np.arange(-0.02, 0.125, 0.01):
        for dy in np.arange(-0.14, 0.145, 0.01):
            other = Pose2(round(grasped.x_m + dx, 3), round(grasped.y_m + dy, 3), 0.0)
            if (
                footprint_distance(bottle, grasped, bottle, other) < 0.003
                or not ws.min_m[0] + 0.04 < other.x_m < ws.max_m[0] - 0.04
            ):
                continue
            if corridor.access(robot_pose, bottle, grasped, [(bottle, other)], none) != MANIPULABLE:
                continue
            free += 1
            paths, _ = timer.arm_plan(robot_pose, GraspTarget(), ((bottle, other), (bottle, grasped)))
            admitted_but_refused += paths is None
    assert free > 200
    # The grid samples the corridor at cell centres: a sliver thinner than a cell may slip through
    # (2, 0 and 2 here since grasps stop their fingertips inside the object; 5, 5 and 15 before).
    assert admitted_but_refused <= 3


def test_coal_refuses_no_grasp_near_the_back_board_that_the_arm_can_make(scene_and_reach, cell):
    # Coal's reach sweeps the arm to where the motion layer's grasp stops (short of the back
    # board), not to the object's centre: a target in the deepest row is not declared ungraspable
    # while the arm can grasp it (g's draw 13 of the closed loop: x = 0.94 m, 12 mm from the board).
    from tamp.actions import GraspTarget

    reach = scene_and_reach[2]
    ws, timer, none = cell.workspace, cell.timer, cell.none
    bottle = Cylinder(0.033, 0.12)
    graspable = refused = 0
    for x in np.arange(0.90, ws.max_m[0] - bottle.radius_m, 0.01):
        for robot_pose, y in ((0, 0.15), (1, 0.0), (2, -0.15)):
            target = Pose2(round(float(x), 3), y, 0.0)
            if timer.evaluate(robot_pose, GraspTarget(), ((bottle, target),)) is None:
                continue
            graspable += 1
            refused += reach.access(robot_pose, bottle, target, [], none) != MANIPULABLE
    assert graspable >= 9  # up to x = 0.94 m from every pose
    assert refused == 0


@pytest.mark.parametrize("robot_pose", first_fast([0, 2]))
def test_a_large_objects_grasp_is_judged_by_its_fingers_not_by_its_push(cell, robot_pose):
    # A box too wide for the open gripper to surround is pushed from its side, but it is grasped
    # across its narrow side with the fingers in past its near face: a neighbour beside it blocks
    # the grasp, not the push. Judged by the motion layer's own grasp (coal and OMPL) over a grid
    # of neighbours, the grasp's corridor admits what the fingers can make; the push's would not.
    from tamp.actions import GraspPlace
    from tamp.footprint_distance import footprint_distance
    from tamp.geometry import Box

    arm, corridor, timer, none = cell.arm, cell.corridor, cell.timer, cell.none
    box, bottle = Box((0.058, 0.103, 0.2)), Cylinder(0.02, 0.15)
    assert arm.is_large(box)
    # Its narrow side across the fingers: they hold it as it stands.
    approach = arm.approach_yaw_deg(cell.poses[robot_pose], 0.80, 0.0)
    grasped = Pose2(0.80, 0.0, round(approach + 90.0) % 180.0)
    admitted = {False: 0, True: 0}
    refused = {False: 0, True: 0}
    for dx in np.arange(-0.06, 0.08, 0.02):
        for dy in np.arange(-0.10, 0.105, 0.01):
            other = Pose2(round(grasped.x_m + dx, 3), round(grasped.y_m + dy, 3), 0.0)
            if footprint_distance(box, grasped, bottle, other) < 0.003:
                continue
            access = {
                g: corridor.access(robot_pose, box, grasped, [(bottle, other)], none, grasping=g) for g in admitted
            }
            if MANIPULABLE not in access.values():
                continue
            paths, failed = timer.arm_plan(
                robot_pose, GraspPlace(1, Pose2(0.70, -0.2, 90.0)), ((bottle, other), (box, grasped))
            )
            for grasping, a in access.items():
                admitted[grasping] += a == MANIPULABLE
                refused[grasping] += a == MANIPULABLE and failed == "grasp"
    assert admitted[True] > 40
    assert refused[True] <= 1  # a sliver thinner than a floor cell (test_coal_access_classes)
    assert refused[False] >= 4  # the neighbours beside the box the fingers would touch


@pytest.mark.parametrize("robot_pose", [0, 1, 2])
def test_a_bottle_right_in_front_of_another_is_grasped_without_touching_it(cell, robot_pose):
    # The neighbour stands 1 cm behind the grasped bottle along the approach. The fingertips stop
    # inside the grasped bottle's far side, so the corridor admits the grasp and the motion layer
    # makes it; at the grasp they are within the bottle (by forward kinematics).
    import math

    from tamp.actions import GraspTarget
    from tamp.visibility import T_world_base

    poses, arm, corridor, timer = cell.poses, cell.arm, cell.corridor, cell.timer
    bottle, grasped = Cylinder(0.033, 0.22), Pose2(0.76, 0.0, 0.0)
    yaw = math.radians(arm.approach_yaw_deg(poses[robot_pose], grasped.x_m, grasped.y_m))
    d = 2 * bottle.radius_m + 0.01
    behind = Pose2(round(grasped.x_m + d * math.cos(yaw), 4), round(grasped.y_m + d * math.sin(yaw), 4), 0.0)
    none = cell.none
    assert corridor.access(robot_pose, bottle, grasped, [(bottle, behind)], none) == MANIPULABLE
    paths, failed = timer.arm_plan(robot_pose, GraspTarget(), ((bottle, behind), (bottle, grasped)))
    assert failed is None
    q_grasp = next(path[-1] for name, path, _ in paths if name == "approach")
    T = T_world_base(poses[robot_pose]) @ timer.robot.forward(q_grasp)
    tip = T[:3, 3] + arm.fingertip_reach_m * T[:3, 0]
    assert math.hypot(tip[0] - grasped.x_m, tip[1] - grasped.y_m) < bottle.radius_m - 0.009
    assert math.hypot(T[0, 3] - grasped.x_m, T[1, 3] - grasped.y_m) < bottle.radius_m - 0.014  # the fingers close on it
