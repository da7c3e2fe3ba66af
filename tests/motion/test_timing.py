"""The ActionTimer contract, the same tests over every implementation (FixedTimes, MotionTimes)."""

from __future__ import annotations

import dataclasses

import pytest

from motion.timing import MotionTimes
from tamp.actions import Move, PushAside
from tamp.corridor_reach import CorridorReach
from tamp.geometry import Pose2
from tamp.manipulation import ArmGeometry
from tamp.planner import PlanOptions, fixed_times, plan_scene
from tamp.problem import build_problem
from tamp.search_planner import ObjectSearch
from tamp.world import load_scene
from tests.conftest import BUDGET, ROOT, SAFETY_S


def _timers(scene, problem):
    return {
        "fixed": fixed_times(scene.robot),
        "motion": MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, seed=0),
    }


@pytest.fixture(scope="module")
def world():
    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    search = ObjectSearch(
        problem, fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses), arm
    )
    return scene, problem, search


@pytest.mark.parametrize("kind", ["fixed", "motion"])
def test_lower_bound_never_exceeds_the_real_time(world, kind):
    scene, problem, search = world
    timer = _timers(scene, problem)[kind]
    node = search.start()
    objects = tuple(search.objects(node.poses))
    checked = feasible = manipulations = 0
    for r in range(search.n_poses):
        probe = type(node)(r, node.poses, node.revealed)
        for action, _ in search.actions(probe)[:25]:
            lb = timer.lower_bound_s(r, action, objects)
            t = timer.time_s(r, action, objects)
            checked += 1
            assert lb >= 0
            if not isinstance(action, Move):
                # the object's own bound holds for each of its manipulations, wherever it is put
                own = timer.manipulation_lower_bound_s(r, *objects[action.obj])
                assert timer.min_manipulation_s() <= own <= lb + 1e-9, (action, own, lb)
                manipulations += 1
            if t is not None:
                feasible += 1
                assert lb <= t + 1e-9, (action, lb, t)
                assert timer.time_s(r, action, objects) == t  # cached, the same answer
    assert checked > 20 and feasible > 5 and manipulations > 10
    assert timer.min_action_s() <= min(
        timer.lower_bound_s(0, Move(1), objects), timer.lower_bound_s(1, Move(0), objects)
    )


@pytest.mark.parametrize("kind", ["fixed", pytest.param("motion", marks=pytest.mark.slow)])
def test_timer_plans_scene_a_and_plan_is_consistent(kind):
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    problem = build_problem(scene)
    timer = _timers(scene, problem)[kind]
    plan = plan_scene(
        scene, PlanOptions(times=kind, time_limit_s=SAFETY_S, max_expansions=BUDGET), timer=timer, problem=problem
    )
    assert plan.success
    d = plan.to_dict()
    assert d["search"]["expected_time_s"] == pytest.approx(
        sum(a["revealed"] * a["cumulative_time_s"] for a in d["search"]["actions"]), abs=1e-3
    )
    if kind == "motion":
        assert d["stats"]["motion_plans"] > 0
        # Lazy evaluation: far fewer real motion plans than generated edges.
        assert d["stats"]["motion_plans"] < d["stats"]["nodes_generated"]
        for a in d["search"]["actions"]:
            if a["type"] != "move":
                assert sum(m["time_s"] for m in a["motions"]) < a["time_s"]  # plus the overheads


@pytest.mark.slow
def test_motion_times_same_seed_same_plan_json():
    outs = []
    for _ in range(2):
        scene = load_scene(ROOT / "configs/scenes/b.yaml")
        problem = build_problem(scene)
        timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, seed=5)
        outs.append(
            plan_scene(
                scene,
                PlanOptions(times="motion", seed=5, time_limit_s=SAFETY_S, max_expansions=BUDGET),
                timer=timer,
                problem=problem,
            ).to_json(timing=False)
        )
    assert outs[0] == outs[1]


def test_motion_times_keep_the_arm_out_of_possible_target_poses(world):
    from tamp.actions import GraspPlace
    from tamp.geometry import Box, Pose2

    scene, problem, _ = world
    timer = _timers(scene, problem)["motion"]
    objects = tuple(problem.objects())
    grasp_place = GraspPlace(0, Pose2(0.68, 0.2, 0.0))  # bottle_1 (0.70, 0.08) to the left front

    def feasible(r, hidden):
        return timer.evaluate(r, grasp_place, objects, hidden) is not None

    where_it_goes = ((Box((0.04, 0.04, 0.12)), Pose2(0.68, 0.2, 0.0)),)
    in_front = ((Box((0.04, 0.02, 0.12)), Pose2(0.655, 0.08, 0.0)),)  # on the hand's way in
    right_behind = ((Box((0.02, 0.02, 0.12)), Pose2(0.75, 0.08, 0.0)),)  # where only fingertips pass
    for r in range(len(problem.robot_poses.poses)):
        assert feasible(r, ()) and feasible(r, right_behind)
        assert not feasible(r, where_it_goes) and not feasible(r, in_front)


def test_a_base_move_is_planned_once_whatever_stands_in_the_shelf(world):
    """The geometric question of a move between candidates is the two poses: the footprint stays
    outside the shelf, so the objects' poses cannot change its plan (planned again for every
    arrangement, base moves would be more than half of scene g's 2003 motion plans)."""
    scene, problem, search = world
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, seed=0)
    objects = tuple(search.objects(search.start().poses))
    moved = ((objects[0][0], Pose2(0.70, 0.2, 0.0)),) + objects[1:]
    first = timer.evaluate(1, Move(0), objects)
    assert first is not None and timer.motion_plans == 1
    assert timer.evaluate(1, Move(0), moved) == first and timer.evaluate(1, Move(0), ()) == first
    assert timer.motion_plans == 1
    assert timer.evaluate(1, Move(2), objects) is not None and timer.motion_plans == 2


def test_a_large_object_s_own_bound_holds_for_each_of_its_pushes():
    # g's box alone in the shelf: pushed either way from every robot pose, too wide to grasp.
    base = load_scene(ROOT / "configs/scenes/g.yaml")
    scene = dataclasses.replace(base, objects=tuple(o for o in base.objects if o.id == "box"))
    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    search = ObjectSearch(
        problem, fixed_times(scene.robot), CorridorReach(scene.workspace, arm, problem.robot_poses.poses), arm
    )
    timer = _timers(scene, problem)["motion"]
    node = search.start()
    objects = tuple(search.objects(node.poses))
    pushes = 0
    for r in range(search.n_poses):
        own = timer.manipulation_lower_bound_s(r, *objects[0])
        assert own > timer.min_manipulation_s()  # its own motions count, not the least of any action
        for action, _ in search.actions(type(node)(r, node.poses, node.revealed)):
            if isinstance(action, PushAside):
                t = timer.time_s(r, action, objects)
                assert own <= timer.lower_bound_s(r, action, objects) + 1e-9
                assert t is None or own <= t + 1e-9
                pushes += 1
    assert pushes >= 6


def test_a_small_target_against_the_back_board_has_no_grasp_a_little_in_front_it_has():
    # A 4 cm target straight ahead. Against the back board the fingertips' clearance from it stops
    # the grasp 2.5 cm short of the target's centre: in front of it, where the simulators close
    # the fingers on nothing. 3 cm in front they reach it.
    from motion.feasible_times import graspable_when_cleared
    from tamp.geometry import Cylinder
    from tamp.planner import plan_grasp
    from tamp.world import Target

    a = load_scene(ROOT / "configs/scenes/a.yaml")
    small = Cylinder(0.02, 0.12)

    def at(x_m):
        return dataclasses.replace(a, objects=(), target=Target(small, Pose2(x_m, 0.0, 0.0)))

    back = a.workspace.max_m[0] - 0.02 - 0.005
    assert not graspable_when_cleared(at(back))
    assert graspable_when_cleared(at(back - 0.03))
    plan = plan_grasp(at(back), PlanOptions(max_expansions=BUDGET, time_limit_s=SAFETY_S))
    assert not plan.grasp["success"] and "cannot be grasped from any robot pose" in plan.grasp["reason"]
    assert plan_grasp(at(back - 0.03), PlanOptions(max_expansions=BUDGET, time_limit_s=SAFETY_S)).grasp["success"]


def test_a_placed_bottle_is_let_go_with_the_fingers_wide_unless_a_neighbour_stands_in_their_way(world):
    # In MuJoCo a bottle set down leans a few degrees as the fingers let go; fingers opened only
    # just past it catch it on the way out and tip it over. They open as wide as they can where
    # the way out is clear for that, else only as far as they were.
    import math

    from tamp.actions import GraspPlace
    from tamp.geometry import Cylinder

    scene, problem, search = world
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, seed=0)
    r = problem.robot_poses.start
    bottle = Cylinder(0.033, 0.22)
    start, place = Pose2(0.70, -0.15, 0.0), Pose2(0.74, 0.10, 0.0)
    action = GraspPlace(0, place)
    spread = scene.robot.gripper.spread_max_m
    pre_shaped = timer.finger_gap_m(r, action, ((bottle, start),))
    assert pre_shaped < spread

    def gaps(objects):
        paths, failed = timer.arm_plan(r, action, objects)
        assert failed is None
        return {name: w.finger_gap_m for name, _, w in paths}

    alone = gaps(((bottle, start),))
    assert alone["lower"] == pre_shaped and alone["retreat"] == alone["home"] == spread
    # A neighbour beside the place, across the approach: 100 mm centre to centre leaves the
    # pre-shaped fingers' outer faces 14 mm clear of it, the wide ones 3 mm into it (by hand, below).
    yaw = math.radians(search.arm.approach_yaw_deg(problem.robot_poses.poses[r], place.x_m, place.y_m))
    side = Pose2(round(place.x_m - 0.095 * math.sin(yaw), 4), round(place.y_m + 0.095 * math.cos(yaw), 4), 0.0)
    thickness = search.arm.finger_thickness_m
    assert 0.10 - 0.033 - (pre_shaped / 2 + thickness) > 0.01 and 0.10 - 0.033 - (spread / 2 + thickness) < 0
    beside = gaps(((bottle, start), (bottle, side)))
    assert beside["retreat"] == beside["home"] == pre_shaped


def test_only_questions_found_infeasible_are_refused_and_the_timer_without_them_drops_just_those():
    # The grasp of a 4 cm target against the back board has no motion; 3 cm in front it has
    # (the test above). Nothing is refused before it is asked; once asked, only the first is.
    from motion.feasible_times import WithoutRefused
    from tamp.actions import GraspTarget
    from tamp.geometry import Cylinder

    a = load_scene(ROOT / "configs/scenes/a.yaml")
    poses = build_problem(a).robot_poses.poses
    motion = MotionTimes.from_spec(a.robot, poses, a.workspace, seed=0)
    fixed = fixed_times(a.robot)
    without = WithoutRefused(fixed, motion)
    back = a.workspace.max_m[0] - 0.02 - 0.005
    at_back, in_front = (((Cylinder(0.02, 0.12), Pose2(x, 0.0, 0.0)),) for x in (back, back - 0.03))
    assert not motion.refused(1, GraspTarget(), at_back)
    assert without.time_s(1, GraspTarget(), at_back) == fixed.time_s(1, GraspTarget(), at_back)
    assert motion.evaluate(1, GraspTarget(), at_back) is None
    assert motion.evaluate(1, GraspTarget(), in_front) is not None
    assert motion.refused(1, GraspTarget(), at_back) and not motion.refused(1, GraspTarget(), in_front)
    assert without.time_s(1, GraspTarget(), at_back) is None
    assert without.time_s(1, GraspTarget(), in_front) == fixed.time_s(1, GraspTarget(), in_front)
