"""What execution learns is kept out of later plans: a later arm action the motion layer cannot
make, grasps that fail whatever stands around them, moves back to poses that have seen the
objects as they stand."""

from __future__ import annotations

import json

import pytest

from bridge.executor import first_infeasible
from bridge.failure_memory import PLACEMENTS_BEFORE_GRASP_BAN, ExcludingTimes, FailureMemory
from bridge.planning_call import FALLBACK_WEIGHT, RuntimeOptions
from motion.timing import MotionTimes
from tamp.actions import GraspPlace, Move
from tamp.geometry import Pose2
from tamp.plan import PlanStep
from tamp.planner import PlanOptions, fixed_times
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import BUDGET, ROOT, SAFETY_S


@pytest.fixture
def at_pose_0():
    """Scene g, its problem, the motion layer for its candidate poses and an empty failure memory,
    as a run stands after its first view at candidate 0."""
    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    problem = build_problem(scene)
    poses = problem.robot_poses
    timer = MotionTimes.from_spec(scene.robot, poses.poses, scene.workspace, 0)
    return scene, problem, timer, FailureMemory(len(poses.poses))


def _alone(timer, robot_pose):
    """The runtime's question to the motion layer: does the grasp fail with only its object there?"""
    return lambda action, objects: timer.arm_plan(robot_pose, action, objects)[1] == "grasp"


def test_a_later_step_without_a_motion_plan_is_banned_before_the_first_is_executed(at_pose_0):
    scene, problem, timer, memory = at_pose_0
    objects = tuple(problem.objects())
    bottle = objects[1][0]
    # bottle_2 goes to the right front, then bottle_1 beside it: 14 mm between the two
    # bottles, where the open fingers do not fit (the fingers' 15 mm and the 5 mm clearance).
    first = GraspPlace(1, Pose2(0.737, -0.2, 0.0))
    after_first = objects[:1] + ((bottle, first.place),) + objects[2:]
    tight = GraspPlace(0, Pose2(0.71, -0.125, 0.0))
    assert timer.arm_plan(0, tight, objects[:1] + ((bottle, Pose2(0.92, 0.2, 0.0)),) + objects[2:])[1] is None
    roomy = GraspPlace(0, Pose2(0.68, 0.14, 0.0))
    assert timer.arm_plan(0, first, objects)[1] is None
    ok = (PlanStep(0, first, objects), PlanStep(0, roomy, after_first), PlanStep(0, Move(1), after_first))
    assert first_infeasible(ok, timer) is None
    bad = (PlanStep(0, first, objects), PlanStep(0, tight, after_first), PlanStep(0, Move(1), after_first))
    step, failed = first_infeasible(bad, timer)
    assert step == bad[1]
    memory.record_failure(step.robot_pose, step.action, step.objects, failed, _alone(timer, 0))
    assert len(memory.bans) == 1
    # The next plan cannot contain it: the planner's timer removes that edge in that world.
    excluding = ExcludingTimes(fixed_times(scene.robot), memory.bans)
    assert excluding.time_s(0, tight, after_first) is None and excluding.time_s(0, roomy, after_first) is not None


def test_a_ban_holds_in_the_world_the_next_view_re_estimates_by_millimetres(at_pose_0):
    """Random draw 17 of the closed-loop benchmark: a placement with no arm motion was planned four
    times over, each view re-estimating the objects by millimetres, some across a centimetre's
    boundary, until the planning time ran out. It stays banned in such a world, not in one where
    an object stands 3 cm away."""
    scene, problem, _, memory = at_pose_0
    objects = tuple(problem.objects())
    s0, p0 = objects[0]
    at = lambda x, y: ((s0, Pose2(x, y, p0.yaw_deg)),) + objects[1:]  # noqa: E731
    place = GraspPlace(1, Pose2(0.71, -0.125, 0.0))
    memory.record_failure(0, place, at(0.7448, 0.0348), "rest", lambda action, objects: False)
    timer = ExcludingTimes(fixed_times(scene.robot), memory.bans)
    assert timer.time_s(0, place, at(0.7453, 0.0352)) is None  # 0.74 -> 0.75 and 0.03 -> 0.04 rounded
    assert timer.time_s(0, place, at(0.7748, 0.0348)) is not None
    assert timer.time_s(1, place, at(0.7448, 0.0348)) is not None  # from another pose


def test_a_grasp_that_fails_with_the_shelf_empty_is_banned_whatever_stands_around_it(at_pose_0):
    scene, problem, timer, memory = at_pose_0
    objects = list(problem.objects())
    bottle = objects[0][0]
    # bottle_1 in the far corner, against the side and back boards: the fingers cannot pass
    # the side board whatever else is in the shelf.
    corner = (bottle, Pose2(0.945, -0.235, 0.0))
    world = tuple([corner] + objects[1:])
    grasp = GraspPlace(0, Pose2(0.68, 0.14, 0.0))
    _, failed = timer.arm_plan(0, grasp, world)
    assert failed == "grasp"
    assert timer.arm_plan(0, GraspPlace(0, grasp.place), (corner,))[1] == "grasp"
    memory.record_failure(0, grasp, world, failed, _alone(timer, 0))
    timer = ExcludingTimes(fixed_times(scene.robot), memory.bans)
    # The others moved (the box pushed aside): still not proposed from this pose.
    moved = (world[0], world[1], (world[2][0], Pose2(0.8, 0.12, 0.0)))
    assert timer.time_s(0, GraspPlace(0, Pose2(0.74, 0.17, 0.0)), moved) is None
    # Elsewhere in the shelf it is.
    free = ((bottle, Pose2(0.70, 0.0, 0.0)),) + world[1:]
    assert timer.time_s(0, GraspPlace(0, grasp.place), free) is not None


def test_a_pose_that_has_seen_the_objects_as_they_stand_is_not_driven_back_to(at_pose_0):
    import numpy as np

    from bridge.planning_call import plan_view
    from tamp.world import RobotPoses

    scene, problem, _, memory = at_pose_0
    objects = tuple(problem.objects())
    fixed = fixed_times(scene.robot)
    # The plan from pose 0 on g starts by driving to another pose to look (nothing seen empty yet).
    seen = np.zeros(scene.workspace.shape, dtype=bool)
    start = RobotPoses(problem.robot_poses.poses, 0)
    # A complete plan is not needed, only its first step: a small budget, and its best partial path.
    options = RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=200))
    first = plan_view(scene, start, seen, False, frozenset(), options, scene.workspace)[1].steps[0].action
    assert isinstance(first, Move)
    # Once that pose has seen these objects (its view is in the model), moving there is banned
    # while searching; with one object moved it is not.
    memory.viewed(first.to_pose, objects)
    banned = memory.excluded()
    timer = ExcludingTimes(fixed, banned)
    assert timer.time_s(0, first, objects) is None
    # Perception's next estimate of the same objects, a few millimetres off: the same arrangement.
    jittered = tuple((shape, Pose2(p.x_m + 0.006, p.y_m - 0.004, p.yaw_deg)) for shape, p in objects)
    assert timer.time_s(0, first, jittered) is None
    moved = objects[:1] + ((objects[1][0], Pose2(0.68, -0.2, 0.0)),) + objects[2:]
    assert timer.time_s(0, first, moved) is not None
    plan = plan_view(scene, start, seen, False, banned, options, scene.workspace)[1]
    assert plan.steps and plan.steps[0].action != first


def test_a_pose_looked_from_since_the_last_arm_action_is_not_driven_back_to(at_pose_0):
    # Seen in part from two poses, objects are estimated centimetres apart (f in the closed-loop benchmark: the
    # robot drove between two poses for 20 actions): a pose whose view came after the last arm
    # action saw the objects as they stand, whatever their estimates now. The plan starts from
    # the current estimate, so its first move there is banned; after an arm action it is not.
    import dataclasses

    scene, problem, _, memory = at_pose_0
    fixed = fixed_times(scene.robot)
    now = dataclasses.replace(
        scene,
        objects=tuple(
            dataclasses.replace(o, pose=Pose2(o.pose.x_m + 0.03, o.pose.y_m - 0.025, o.pose.yaw_deg))
            for o in scene.objects
        ),
    )
    objects = tuple((o.shape, o.pose) for o in now.objects)
    memory.viewed(2, problem.objects())  # as the view from pose 2 estimated them
    timer = ExcludingTimes(fixed, memory.excluded(objects))
    assert timer.time_s(0, Move(2), objects) is None
    assert timer.time_s(0, Move(1), objects) is not None
    moved = objects[:1] + ((objects[1][0], Pose2(0.68, -0.2, 0.0)),) + objects[2:]
    assert timer.time_s(0, Move(2), moved) is not None  # later in a plan, after an arm action
    memory.arm_moved()
    assert ExcludingTimes(fixed, memory.excluded(objects)).time_s(0, Move(2), objects) is not None


def test_a_planning_margin_leaves_out_what_clears_a_neighbour_by_less_than_it(at_pose_0):
    """`plan_clearance_m`: the plan's motion checks keep 3 mm more than execution's, so a step
    that clears its neighbour only within what the next view may move it by is not planned. Scan
    a placement beside another bottle (as in the tight case above) in 1 mm steps: the first one
    the arm can make with execution's clearance is refused with the margin."""
    scene, problem, timer, _ = at_pose_0
    objects = tuple(problem.objects())
    bottle = objects[1][0]
    world = objects[:1] + ((bottle, Pose2(0.737, -0.2, 0.0)),) + objects[2:]
    margin = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, 0, extra_clearance_m=0.003)
    assert margin.clearance_m == pytest.approx(timer.clearance_m + 0.003)
    first_free = None
    for k in range(40):
        step = GraspPlace(0, Pose2(0.71, -0.125 + 0.001 * k, 0.0))
        if timer.arm_plan(0, step, world)[0] is not None:
            first_free = step
            break
    assert first_free is not None and first_free.place.y_m > -0.125
    assert margin.arm_plan(0, first_free, world)[0] is None
    # Farther out, the margin is kept too, and the step is planned.
    far = GraspPlace(0, Pose2(0.71, first_free.place.y_m + 0.01, 0.0))
    assert margin.arm_plan(0, far, world)[0] is not None


def test_a_grasp_plan_the_margin_leaves_out_is_made_without_it():
    """When the margin is what leaves no grasp plan (d trial 7 in the closed-loop benchmark: a motion-checked grasp
    search proved none with 3 mm more, one existed with execution's clearance), the planning call
    plans again without it. A 5 cm margin leaves scene a no grasp plan at all."""
    import numpy as np

    from bridge.planning_call import plan_view
    from motion.feasible_times import FeasibleFixedTimes
    from tamp.planner import plan_grasp

    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    problem = build_problem(scene)
    wide = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, 0, extra_clearance_m=0.05)
    alone = plan_grasp(
        scene,
        PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET),
        timer=FeasibleFixedTimes(fixed_times(scene.robot), wide),
        problem=problem,
    )
    assert not alone.grasp["success"] and alone.grasp["reason"].startswith("no action sequence")
    seen = np.zeros(scene.workspace.shape, dtype=bool)
    plans = {
        m: plan_view(
            scene,
            problem.robot_poses,
            seen,
            True,
            frozenset(),
            RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET), plan_clearance_m=m),
            scene.workspace,
        )[1]
        for m in (0.05, 0.0)
    }
    assert plans[0.05].grasp["success"]
    assert plans[0.05].to_json(timing=False) == plans[0.0].to_json(timing=False)


def test_an_object_no_placement_of_which_the_arm_can_make_is_not_grasped_from_there_again(at_pose_0):
    """g trials 2 and 9 of the closed-loop benchmark: the box turned in the hand, every placement refused one by
    one until the run gave up. After PLACEMENTS_BEFORE_GRASP_BAN placements of one object fail
    from one pose in one world, no placement of it from there is proposed (in that world as the
    next view re-estimates it by millimetres); elsewhere, or with the shelf changed, it is."""
    scene, problem, motion, memory = at_pose_0
    objects = tuple(problem.objects())
    places = [Pose2(0.70 + 0.03 * k, -0.2, 0.0) for k in range(PLACEMENTS_BEFORE_GRASP_BAN + 1)]
    jittered = tuple((s, Pose2(p.x_m + 0.004, p.y_m - 0.003, p.yaw_deg)) for s, p in objects)
    for k, place in enumerate(places[:-1]):
        timer = ExcludingTimes(fixed_times(scene.robot), memory.bans)
        assert timer.time_s(0, GraspPlace(0, places[-1]), jittered) is not None, k
        # The same placement refused twice counts once.
        for _ in range(2):
            world = objects if k % 2 else jittered
            whole = memory.record_failure(0, GraspPlace(0, place), world, "rest", _alone(motion, 0))
        assert whole == (k == len(places) - 2)
    timer = ExcludingTimes(fixed_times(scene.robot), memory.bans)
    assert timer.time_s(0, GraspPlace(0, places[-1]), jittered) is None
    assert timer.time_s(0, GraspPlace(0, places[-1]), objects) is None
    assert timer.time_s(1, GraspPlace(0, places[-1]), objects) is not None  # from another pose
    assert timer.time_s(0, GraspPlace(1, places[-1]), objects) is not None  # another object
    moved = objects[:1] + ((objects[1][0], Pose2(0.68, 0.2, 0.0)),) + objects[2:]
    assert timer.time_s(0, GraspPlace(0, places[-1]), moved) is not None


def test_an_object_the_fingers_closed_on_nothing_is_not_grasped_from_there_whatever_stands_around_it(at_pose_0):
    """g trial 9 of the closed-loop benchmark: the box's grasp closed on nothing from pose 0, again after another
    object was moved, and from pose 1. Closing on nothing depends on the object and the approach:
    once it happened, that object standing there is not grasped from that pose again, whatever
    else moves; from another pose, or once it stands elsewhere, it is. The target's grasp is
    only given up in the world it failed in."""
    from tamp.actions import GraspTarget

    scene, problem, motion, memory = at_pose_0
    objects = tuple(problem.objects())
    fixed = fixed_times(scene.robot)
    box = 2
    place = GraspPlace(box, Pose2(0.74, -0.2, 0.0))
    assert memory.record_failure(0, place, objects, "closed", _alone(motion, 0))
    moved = objects[:1] + ((objects[1][0], Pose2(0.68, 0.2, 0.0)),) + objects[2:]
    re_estimated = objects[:2] + (
        (objects[2][0], Pose2(objects[2][1].x_m + 0.004, objects[2][1].y_m - 0.004, objects[2][1].yaw_deg)),
    )
    timer = ExcludingTimes(fixed, memory.bans)
    for world in (objects, moved, re_estimated):
        assert timer.time_s(0, GraspPlace(box, Pose2(0.83, 0.2, 0.0)), world) is None
    assert timer.time_s(1, place, moved) is not None
    pushed = objects[:2] + ((objects[2][0], Pose2(0.82, 0.12, objects[2][1].yaw_deg)),)
    assert timer.time_s(0, place, pushed) is not None
    # The target: refused again only where it failed.
    with_target = objects + ((scene.target.shape, scene.target.pose),)
    memory.record_failure(0, GraspTarget(), with_target, "closed", _alone(motion, 0))
    timer = ExcludingTimes(fixed, memory.bans)
    assert timer.time_s(0, GraspTarget(), with_target) is None
    assert timer.time_s(0, GraspTarget(), moved + with_target[-1:]) is not None


def test_bans_travel_as_the_json_recordings_keep():
    """A worker and `tamp replan` read the bans a run sent: every kind of key survives the trip,
    and the JSON is the [robot pose, key, world] lists a recording's plan requests hold."""
    from bridge.failure_memory import (
        Ban,
        GraspAloneKey,
        GraspKey,
        MoveKey,
        PlaceKey,
        PushKey,
        TargetGraspKey,
        bans_from_json,
        bans_to_json,
    )

    world = ((0.7, -0.2), (0.82, 0.12))
    bans = {
        Ban(0, MoveKey(2), world),
        Ban(1, PushKey(1, -1, 30), world),
        Ban(0, PlaceKey("grasp_place", 0, 0.74, -0.2), world),
        Ban(2, TargetGraspKey(), world),
        Ban(0, GraspKey(1), world),
        Ban(0, GraspAloneKey(None), world[:1]),
        Ban(1, GraspAloneKey(0), world[:1]),
    }
    items = bans_to_json(bans)
    assert bans_from_json(json.loads(json.dumps(items))) == bans
    assert [0, ["grasp alone", "target"], [[0.7, -0.2]]] in items
    assert [0, ["grasp_place", 0, 0.74, -0.2], [[0.7, -0.2], [0.82, 0.12]]] in items
    with pytest.raises(ValueError, match="not \\[robot pose, key, world\\]"):
        bans_from_json([[0, ["teleport"], []]])


def test_runtime_options_compose_the_plan_options_and_read_the_flat_form():
    plan = PlanOptions(
        planner="astar", time_limit_s=5.0, seed=3, fallback_weight=FALLBACK_WEIGHT, view_while_holding=False
    )
    options = RuntimeOptions(plan, max_steps=7)
    assert RuntimeOptions.from_dict(json.loads(json.dumps(options.to_dict()))) == options
    flat = {"planner": "astar", "times": "fixed", "time_limit_s": 5.0, "seed": 3, "max_steps": 7}
    assert RuntimeOptions.from_dict(flat) == options
    assert options.replace(time_limit_s=None, reach="coal").plan.time_limit_s == 5.0
