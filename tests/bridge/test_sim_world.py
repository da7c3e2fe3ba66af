"""The simulated robot's physics against the motion layer's own plans: a grasp-and-place lands
the object where the plan put it, a push carries it along the arc, base drift is unseen by odometry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from bridge.sim_world import NO_NOISE, ExecutionNoise, SimWorld
from motion.robot import RobotModel
from motion.timing import MotionTimes
from tamp.actions import GraspPlace
from tamp.corridor_reach import CorridorReach
from tamp.geometry import Box, Pose2, canonical_pose
from tamp.manipulation import ArmGeometry, squeeze
from tamp.planner import fixed_times
from tamp.problem import build_problem
from tamp.search_planner import ObjectSearch, SearchOptions
from tamp.world import load_scene
from tests.conftest import ROOT


def _setup(name: str, noise=NO_NOISE):
    scene = load_scene(ROOT / "configs/scenes" / f"{name}.yaml")
    problem = build_problem(scene)
    world = SimWorld(
        scene,
        RobotModel(scene.robot.urdf_path, scene.robot.arm.joints),
        np.random.default_rng(0),
        noise,
        start=problem.robot_poses.poses[problem.robot_poses.start],
    )
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, 0)
    arm = ArmGeometry.from_spec(scene.robot)
    search = ObjectSearch(
        problem,
        fixed_times(scene.robot),
        CorridorReach(scene.workspace, arm, problem.robot_poses.poses),
        arm,
        SearchOptions(),
    )
    return scene, problem, world, timer, search


def _run(world, timer, robot_pose, action, objects, open_w, closed_w, paths=None):
    """Execute an arm action's planned paths (planned here unless given) with the runtime's gripper sequence."""
    paths = timer.arm_paths(robot_pose, action, objects) if paths is None else paths
    assert paths is not None
    open_w = min(open_w, timer.finger_gap_m(robot_pose, action, objects) or open_w)  # pre-shaped, as planned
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
    action = next(
        a
        for a, _ in search.actions(start)
        if isinstance(a, GraspPlace) and timer.evaluate(start.robot_pose, a, objects) is not None
    )
    oid = scene.objects[action.obj].id
    assert _run(world, timer, start.robot_pose, action, objects, scene.robot.gripper.spread_max_m, 0.0)
    x, y = world.objects[oid][1].x_m, world.objects[oid][1].y_m
    assert math.hypot(x - action.place.x_m, y - action.place.y_m) < 0.005
    assert world.held is None
    others = [o.id for o in scene.objects if o.id != oid]
    assert all(
        world.objects[o][1] == next(s.pose for s in scene.objects if s.id == o) for o in others
    )  # nothing else moved
    assert world.collisions == []  # the hand touched only the object it grasped


def test_a_push_carries_the_object_along_the_arc():
    scene, problem, world, timer, search = _setup("g")
    box = next(o for o in scene.objects if o.id == "box")
    # Only the box, at pose 0: a push there is motion-feasible (the bottles would block it).
    world.objects = {"box": (box.shape, box.pose), "target": world.objects["target"]}
    objects = ((box.shape, box.pose),)
    robot_pose = 0
    world.base = world.odom = problem.robot_poses.poses[robot_pose]
    free = np.zeros(scene.workspace.shape[:2], dtype=bool)
    pushes = search.moves.pushes(robot_pose, [box.shape], [box.pose], 0, free)
    push = next(p for p in pushes if timer.evaluate(robot_pose, p, objects) is not None)
    _run(world, timer, robot_pose, push, objects, scene.robot.gripper.spread_max_m, 0.0)
    end = world.objects["box"][1]
    moved = math.hypot(end.x_m - box.pose.x_m, end.y_m - box.pose.y_m)
    predicted = math.hypot(push.to.x_m - box.pose.x_m, push.to.y_m - box.pose.y_m)
    assert moved > 0.5 * predicted  # carried, in the push's direction
    assert (end.y_m - box.pose.y_m) * (push.to.y_m - box.pose.y_m) > 0
    assert math.hypot(end.x_m - push.to.x_m, end.y_m - push.to.y_m) < 0.03
    assert world.collisions == []  # pushing is the hand on the box, not a collision


def test_a_push_is_checked_against_the_box_where_it_has_carried_it():
    # Draw 12 of scene g: the box turned 125 degrees in the middle of the shelf, pushed 10 degrees
    # from pose 0 with the hand upright. As the box is carried along, the wrist trails the hand
    # through where the box stood: only a check against the box where it then stands finds that
    # nothing but the hand touched it.
    scene, problem, world, timer, search = _setup("g")
    box = next(o for o in scene.objects if o.id == "box")
    box = dataclasses.replace(box, pose=Pose2(0.83, 0.017, 125.0))
    objects = ((box.shape, box.pose),)
    free = np.zeros(scene.workspace.shape[:2], dtype=bool)
    push = next(p for p in search.moves.pushes(0, [box.shape], [box.pose], 0, free) if p.angle_deg == 10.0)
    assert timer.evaluate(0, push, objects) is not None
    w = SimWorld(scene, world.robot, np.random.default_rng(0), NO_NOISE, start=problem.robot_poses.poses[0])
    w.objects = {"box": (box.shape, box.pose), "target": w.objects["target"]}
    _run(w, timer, 0, push, objects, scene.robot.gripper.spread_max_m, 0.0)
    assert math.hypot(w.objects["box"][1].x_m - box.pose.x_m, w.objects["box"][1].y_m - box.pose.y_m) > 0.03
    assert w.collisions == []


def test_a_box_near_a_side_board_is_pushed_away_from_it_with_the_hand_upright():
    """g trial 1 of the closed-loop benchmark: the box's right face 13.5 cm from the right board. With the palm
    flat the closed hand is 14 cm across the push and cannot get in beside it, and a push the
    other way runs into the board at once; with the wrist rolled upright it is 5 cm across: the
    corridor admits the push away from the board, the motion layer plans it (the real hand
    geometry, rolled), and in the simulator the box ends where the plan says."""
    scene, problem, world, timer, search = _setup("g")
    shape = next(o for o in scene.objects if o.id == "box").shape
    pose = Pose2(0.827126, -0.029757, 170.0)
    world.objects = {"box": (shape, pose), "target": world.objects["target"]}
    objects = ((shape, pose),)
    free = np.zeros(scene.workspace.shape[:2], dtype=bool)
    flat_arm = dataclasses.replace(search.arm, push_upright=False)
    flat = ObjectSearch(
        problem,
        fixed_times(scene.robot),
        CorridorReach(scene.workspace, flat_arm, problem.robot_poses.poses),
        flat_arm,
        SearchOptions(),
    )
    assert search.arm.push_upright and search.arm.push_hand_width_m == 0.05 and flat_arm.push_hand_width_m == 0.14
    for r in range(len(problem.robot_poses.poses)):
        assert not [p for p in flat.moves.pushes(r, [shape], [pose], 0, free) if p.direction > 0]
    robot_pose = 0
    world.base = world.odom = problem.robot_poses.poses[robot_pose]
    pushes = [p for p in search.moves.pushes(robot_pose, [shape], [pose], 0, free) if p.direction > 0]
    assert pushes
    push = max(pushes, key=lambda p: p.angle_deg)
    assert timer.evaluate(robot_pose, push, objects) is not None
    _run(world, timer, robot_pose, push, objects, scene.robot.gripper.spread_max_m, 0.0)
    end = world.objects["box"][1]
    assert end.y_m - pose.y_m > 0.5 * (push.to.y_m - pose.y_m) > 0.05  # carried away from the board
    assert math.hypot(end.x_m - push.to.x_m, end.y_m - push.to.y_m) < 0.03
    assert world.collisions == []


def test_an_arm_motion_into_a_board_is_counted_as_a_collision():
    scene, problem, world, *_ = _setup("a")
    world.objects = {"target": world.objects["target"]}
    # A configuration whose gripper frame lies inside the floor board (FK), within the cell's x-y.
    rng = np.random.default_rng(0)
    lo, hi = world.robot.model.lowerPositionLimit, world.robot.model.upperPositionLimit
    ws = scene.workspace
    floor_lo, floor_hi = ws.boards()[0]
    inside = None
    for _ in range(20000):
        q = lo + (hi - lo) * rng.random(len(lo))
        p = (world.robot.forward(q))[:3, 3] + [world.base.x_m, world.base.y_m, 0.0]
        if all(floor_lo[i] + 0.005 < p[i] < floor_hi[i] - 0.005 for i in range(3)) and ws.min_m[0] + 0.05 < p[0]:
            inside = q
            break
    assert inside is not None
    world.execute([(list(world.q), 0.0), (list(inside), 1.0)], "grasp object 1: approach")
    # one line per command, naming the floor board and the motion the runtime said it was
    assert len(world.collisions) == 1 and "board_0" in world.collisions[0]
    assert world.collisions[0].endswith("(grasp object 1: approach)")


def test_base_drift_is_unseen_by_odometry():
    scene, problem, world, *_ = _setup(
        "a", ExecutionNoise(base_sigma_m=0.01, base_sigma_deg=1.0, place_sigma_m=0.0, sensor=None)
    )
    goal = problem.robot_poses.poses[0]
    world.goto([(goal.x_m, goal.y_m, goal.yaw_rad)])
    assert (
        world.odom == Pose2(goal.x_m, goal.y_m, goal.yaw_deg)
        or math.hypot(world.odom.x_m - goal.x_m, world.odom.y_m - goal.y_m) < 1e-6
    )
    assert math.hypot(world.base.x_m - goal.x_m, world.base.y_m - goal.y_m) > 1e-4


def test_closed_loop_trials_keep_targets_the_gripper_can_reach_once_the_shelf_is_cleared():
    """The closed loop's rule (benchmark.redraw_until + motion.timing.graspable_when_cleared)
    against the palm by hand and against the simulator's physics."""
    from motion.feasible_times import graspable_when_cleared
    from tamp.actions import GraspTarget
    from tamp.benchmark import redraw_until, trial_scene

    scene = load_scene(ROOT / "configs/scenes/e.yaml")
    palm_half = scene.robot.gripper.palm_width_m / 2
    for trial in range(4):
        drawn = trial_scene(scene, trial, 0, "search")
        ws, p = drawn.workspace, drawn.target.pose
        side_gap = min(p.y_m - ws.min_m[1], ws.max_m[1] - p.y_m)
        # By hand: the 14 cm palm follows the fingers into the cell; nearer a side board than half
        # of it, no approach gets there; 1 cm more and one does (e's targets all sit 3-17 cm deep).
        if side_gap < palm_half:
            assert not graspable_when_cleared(drawn), trial
            kept = redraw_until(scene, trial, 0, graspable_when_cleared)
            assert kept != drawn and graspable_when_cleared(kept)
        elif side_gap > palm_half + 0.01:
            assert graspable_when_cleared(drawn), trial
            assert redraw_until(scene, trial, 0, graspable_when_cleared) == drawn  # the first draw is the thesis's
    # The simulator holds a kept target after the motion layer's grasp with the shelf cleared.
    kept = redraw_until(scene, 2, 0, graspable_when_cleared)
    problem = build_problem(kept)
    world = SimWorld(kept, RobotModel(kept.robot.urdf_path, kept.robot.arm.joints), np.random.default_rng(0), NO_NOISE)
    world.objects = {"target": world.objects["target"]}
    timer = MotionTimes.from_spec(kept.robot, problem.robot_poses.poses, kept.workspace, 0)
    objects = ((kept.target.shape, kept.target.pose),)
    r = next(r for r in range(len(problem.robot_poses.poses)) if timer.evaluate(r, GraspTarget(), objects) is not None)
    world.base = world.odom = problem.robot_poses.poses[r]
    for name, path, _ in timer.arm_paths(r, GraspTarget(), objects):
        if name == "approach":
            world.gripper(timer.finger_gap_m(r, GraspTarget(), objects))
        world.execute([(list(q), 0.1 * k) for k, q in enumerate(path)])
        if name == "approach":
            world.gripper(0.0)
    assert world.held == "target" and world.collisions == []


def test_every_grasp_the_motion_layer_accepts_on_scene_g_runs_collision_free_in_the_simulator():
    """The planner's collision model against the simulator's (coal on the true world, no
    clearance): the arm may straddle what it grasps, nothing else may touch it."""
    scene, problem, world, timer, search = _setup("g")
    start = search.start()
    objects = tuple(search.objects(start.poses))
    accepted = 0
    for r in range(len(problem.robot_poses.poses)):
        for action, _ in search.actions(dataclasses.replace(start, robot_pose=r)):
            if not isinstance(action, GraspPlace) or timer.evaluate(r, action, objects) is None:
                continue
            # Planned again for execution, as the runtime does; OMPL's random stream is process-wide,
            # so a motion found once may not be found again (the executor then reports no motion).
            paths = timer.arm_paths(r, action, objects)
            if paths is None:
                continue
            w = SimWorld(scene, world.robot, np.random.default_rng(0), NO_NOISE, start=problem.robot_poses.poses[r])
            _run(w, timer, r, action, objects, scene.robot.gripper.spread_max_m, 0.0, paths)
            assert w.collisions == [], (r, action, w.collisions)
            accepted += 1
    assert accepted > 0
    # The box (8 x 22 x 25 cm) alone, the bottles gone: the gripper stops short so that the palm
    # meets its near face (the fingers straddle its front); in the simulator that grasp holds it
    # and touches nothing else. (Centred on the box, palm and wrist went into it.)
    box = next(o for o in scene.objects if o.id == "box")
    alone = ((box.shape, box.pose),)
    held = 0
    for r in range(len(problem.robot_poses.poses)):
        action = GraspPlace(0, canonical_pose(box.pose.x_m - 0.05, box.pose.y_m, box.pose.yaw_deg))
        if timer.arm_paths(r, action, alone) is None:
            continue
        w = SimWorld(scene, world.robot, np.random.default_rng(0), NO_NOISE, start=problem.robot_poses.poses[r])
        w.objects = {"box": (box.shape, box.pose), "target": w.objects["target"]}
        assert _run(w, timer, r, action, alone, scene.robot.gripper.spread_max_m, 0.0)
        assert w.collisions == [], w.collisions
        held += 1
    assert held > 0


def test_a_bottle_right_in_front_of_another_is_grasped_and_placed_without_touching_it():
    # Its fingertips stop inside the grasped bottle (`ArmGeometry.grasp_shift_m`): the bottle 1 cm
    # behind is not touched, and the fingers still close on the grasped one.
    scene, problem, world, timer, search = _setup("a")
    bottle = scene.objects[0].shape
    r = problem.robot_poses.start
    front = Pose2(0.76, 0.0, 0.0)
    yaw = math.radians(search.arm.approach_yaw_deg(problem.robot_poses.poses[r], front.x_m, front.y_m))
    d = 2 * bottle.radius_m + 0.01
    behind = canonical_pose(front.x_m + d * math.cos(yaw), front.y_m + d * math.sin(yaw), 0.0)
    world.objects = {"front": (bottle, front), "behind": (bottle, behind), "target": world.objects["target"]}
    action = GraspPlace(0, Pose2(0.70, -0.18, 0.0))
    objects = ((bottle, front), (bottle, behind))
    assert _run(world, timer, r, action, objects, scene.robot.gripper.spread_max_m, 0.0)
    assert world.collisions == []
    assert world.objects["behind"] == (bottle, behind)
    placed = world.objects["front"][1]
    assert math.hypot(placed.x_m - 0.70, placed.y_m + 0.18) < 0.005


def test_the_wrist_camera_sees_the_object_ahead_at_the_pre_grasp():
    scene, problem, world, timer, search = _setup("a")
    start = search.start()
    objects = tuple(search.objects(start.poses))
    action = next(
        a
        for a, _ in search.actions(start)
        if isinstance(a, GraspPlace) and timer.evaluate(start.robot_pose, a, objects) is not None
    )
    for name, path, _ in timer.arm_paths(start.robot_pose, action, objects):
        world.execute([(list(q), 0.1 * k) for k, q in enumerate(path)])
        if name == "home to pre-grasp":
            break  # at the grasp itself the object is nearer than the near-range camera's 15 cm
    cloud, T = world.wrist_cloud()
    cam = scene.robot.wrist_camera
    assert cloud.points.shape == (cam.height_px, cam.width_px, 3)
    # Ground truth from the ray caster's labels: the image centre is the object about to be grasped.
    cy, cx = cam.height_px // 2, cam.width_px // 2
    centre = cloud.labels[cy - 10 : cy + 10, cx - 10 : cx + 10].ravel()
    labels, counts = np.unique(centre[centre >= 0], return_counts=True)
    assert cloud.names[labels[np.argmax(counts)]] == scene.objects[action.obj].id
    assert cam.min_range_m < np.nanmedian(cloud.points[cy - 10 : cy + 10, cx - 10 : cx + 10, 2]) < 0.4  # close, m


def test_a_box_grasped_across_a_corner_lands_where_the_plan_puts_it():
    # The palm stops at the near corner, deeper from the box's centre than at a face: closing
    # turns the box about its centre, so it sits that far ahead of the gripper until it is placed.
    scene, problem, world, timer, search = _setup("a")
    box = dataclasses.replace(scene.objects[0], id="box", shape=Box((0.08, 0.12, 0.12)), pose=Pose2(0.76, 0.0, 0.0))
    robot_pose = problem.robot_poses.start
    approach = math.degrees(timer.approaches.approach_yaw_rad(robot_pose, box.pose))
    box = dataclasses.replace(box, pose=canonical_pose(0.76, 0.0, approach + 45.0))
    world.objects = {"box": (box.shape, box.pose), "target": world.objects["target"]}
    objects = ((box.shape, box.pose),)
    settled = approach + squeeze(box.shape, box.pose.yaw_deg - approach)
    corner_shift = timer.approaches.grasp_shift(robot_pose, box.shape, box.pose)[1]
    face_shift = timer.approaches.grasp_shift(robot_pose, box.shape, Pose2(0.76, 0.0, settled))[1]
    assert corner_shift - face_shift > 0.01  # the case this is about
    place = None
    for x, y in ((0.72, 0.12), (0.72, -0.12), (0.70, 0.10)):
        turn = math.degrees(timer.approaches.approach_yaw_rad(robot_pose, Pose2(x, y, 0.0))) - approach
        action = GraspPlace(0, canonical_pose(x, y, settled + turn))
        if timer.evaluate(robot_pose, action, objects) is not None:
            place = action
            break
    assert place is not None
    assert _run(world, timer, robot_pose, place, objects, scene.robot.gripper.spread_max_m, 0.0)
    end = world.objects["box"][1]
    assert math.hypot(end.x_m - place.place.x_m, end.y_m - place.place.y_m) < 0.003
    assert world.collisions == []
