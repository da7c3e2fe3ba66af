"""coal collision checks: hand cases, and the cached-GJK pitfall against fresh checks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from motion.collision import CollisionWorld
from motion.robot import RobotModel, horizontal_ik
from motion.timing import MotionTimes
from motion.worlds import MotionWorlds
from tamp.geometry import Box, Cylinder, Pose2, Prism
from tamp.visibility import T_world_base
from tamp.world import load_scene
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def setup():
    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    robot = RobotModel(scene.robot.urdf_path, scene.robot.arm.joints)
    return scene, robot


def test_reaching_through_an_object_collides(setup):
    scene, robot = setup
    bottle = Cylinder(0.033, 0.22)
    world = CollisionWorld(
        robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, [(bottle, Pose2(0.72, 0.0, 0.0))], clearance_m=0.0
    )
    behind = horizontal_ik(robot.kinematics, np.array([0.86, 0.0, 1.04]))
    beside = horizontal_ik(robot.kinematics, np.array([0.86, 0.15, 1.04]))
    assert world.check(behind)  # the forearm passes through the bottle
    assert not world.check(beside)
    assert not world.check(np.radians([0, -70, 140, -70, 0]))  # home
    # Into the left board: far to the left inside the shelf.
    assert world.check(horizontal_ik(robot.kinematics, np.array([0.80, 0.29, 1.04])))


def test_clearance_margin_counts(setup):
    scene, robot = setup
    bottle = Cylinder(0.033, 0.22)
    # The gripper beside the bottle, about 2 cm clear of it.
    q = horizontal_ik(robot.kinematics, np.array([0.80, 0.0, 1.04]))
    near = [(bottle, Pose2(0.80, 0.125, 0.0))]
    assert not CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, near, clearance_m=0.0).check(q)
    assert CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, near, clearance_m=0.05).check(q)


def test_reused_world_agrees_with_fresh_checks(setup):
    """The known coal pitfall: a reused GeometryData with the cached GJK guess missed collisions."""
    scene, robot = setup
    rng = np.random.default_rng(1)
    objects = [(o.shape, o.pose) for o in scene.objects]
    reused = CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, objects)
    lo, hi = np.array(robot.kinematics.lower_rad), np.array(robot.kinematics.upper_rad)
    mismatches = hits = 0
    for _ in range(400):
        q = rng.uniform(lo, hi)
        fresh = CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, objects).check(q)
        hits += fresh
        mismatches += reused.check(q) != fresh
    assert hits > 20 and mismatches == 0


def test_possible_target_poses_keep_the_arm_out_but_not_the_fingertips(setup):
    scene, robot = setup
    # Gripper centre at x 0.80 (ario.urdf): the palm spans x 0.71..0.77, the open fingers
    # x 0.77..0.84 at y +-0.062. A 2 cm block at the left fingertip, and one in the palm.
    q = horizontal_ik(robot.kinematics, np.array([0.80, 0.0, 1.04]))
    at_fingertip = [(Box((0.02, 0.01, 0.12)), Pose2(0.825, 0.062, 0.0))]
    in_palm = [(Box((0.02, 0.02, 0.12)), Pose2(0.75, 0.0, 0.0))]
    T = T_world_base(Pose2(0, 0, 0))
    assert CollisionWorld(robot, T, scene.workspace, at_fingertip, clearance_m=0.0).check(
        q
    )  # as an object: a collision
    assert not CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.0, keep_out=at_fingertip).check(q)
    assert CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.0, keep_out=in_palm).check(q)
    assert not CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.0).check(q)
    # A held bottle counts too: its 66 mm body in the gripper, against a block where it hangs.
    held = (Cylinder(0.033, 0.22), np.eye(4))
    under = [(Box((0.02, 0.02, 0.12)), Pose2(0.80, 0.0, 0.0))]
    assert not CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.0, keep_out=under).check(q)
    assert CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.0, keep_out=under, held=held).check(q)


def test_a_held_object_may_touch_a_possible_target_pose_but_not_enter_it(setup):
    scene, robot = setup
    q = horizontal_ik(robot.kinematics, np.array([0.70, 0.0, 1.06]))
    held = (Cylinder(0.033, 0.22), np.eye(4))  # lifted 2 cm; its surface at x 0.733
    T = T_world_base(Pose2(0, 0, 0))

    def hits(near_face_x: float) -> bool:
        box = [(Box((0.02, 0.02, 0.12)), Pose2(near_face_x + 0.01, 0.0, 0.0))]
        return CollisionWorld(robot, T, scene.workspace, [], clearance_m=0.005, keep_out=box, held=held).check(q)

    assert not hits(0.7335)  # a cell touching the bottle: where it would be drawn back from
    assert not hits(0.730)  # 3 mm: within the half cell a cell may overshoot a pose's footprint
    assert hits(0.725)  # 8 mm inside it


def test_a_held_object_keeps_its_own_clearance_from_objects_but_not_from_the_floor(setup):
    scene, robot = setup
    q = horizontal_ik(robot.kinematics, np.array([0.70, 0.0, 1.06]))
    held = (Cylinder(0.033, 0.22), np.eye(4))  # lifted 2 cm above the floor; its surface at x 0.733
    T = T_world_base(Pose2(0, 0, 0))
    # between the fingertips, 15 mm ahead of the held bottle (and over 2 cm from the fingers)
    beside = [(Cylinder(0.033, 0.22), Pose2(0.70 + 0.033 + 0.015 + 0.033, 0.0, 0.0))]

    def hits(held_clearance_m: float | None, objects=beside) -> bool:
        return CollisionWorld(
            robot, T, scene.workspace, objects, clearance_m=0.005, held=held, held_clearance_m=held_clearance_m
        ).check(q)

    assert not hits(None) and not hits(0.01)  # the collision clearance, 5 mm, and 10 mm: free
    assert hits(0.02)  # 20 mm: the neighbour 15 mm away is too close
    assert not hits(0.03, objects=[])  # the floor 2 cm below keeps the collision clearance only


def _shelf_configurations(robot, rng, n):
    """Arm configurations reaching to random points in the shelf (many touch its objects)."""
    out = []
    while len(out) < n:
        q = horizontal_ik(robot.kinematics, rng.uniform((0.6, -0.25, 1.0), (0.95, 0.25, 1.12)))
        if q is not None:
            out.append(q)
    return out


def _moved(objects, rng):
    return [
        (s, Pose2(p.x_m + rng.uniform(-0.08, 0.08), p.y_m + rng.uniform(-0.08, 0.08), p.yaw_deg)) for s, p in objects
    ]


def test_a_world_placed_anew_answers_as_one_built_there(setup):
    scene, robot = setup
    rng = np.random.default_rng(4)
    objects = [(o.shape, o.pose) for o in scene.objects]
    box = Box((0.05, 0.05, 0.1))
    base = T_world_base(Pose2(0, 0, 0))
    world = CollisionWorld(robot, base, scene.workspace, objects, keep_out=[(box, Pose2(0.9, 0.0, 0.0))])
    touching = 0
    for _ in range(8):
        moved, keep_out = _moved(objects, rng), [(box, Pose2(*rng.uniform((0.7, -0.2, 0.0), (0.95, 0.2, 0.0))))]
        world.place(moved, keep_out=keep_out)
        fresh = CollisionWorld(robot, base, scene.workspace, moved, keep_out=keep_out)
        for q in _shelf_configurations(robot, rng, 40):
            assert world.contacts(q) == fresh.contacts(q)
            touching += any(b.startswith(("object", "hidden")) for _, b in fresh.contacts(q))
    assert touching > 20
    with pytest.raises(ValueError, match="layout"):
        world.place(objects[:-1])


def test_segments_remembered_per_obstacle_answer_as_checked_afresh(setup):
    scene, robot = setup
    rng = np.random.default_rng(6)
    objects = [(o.shape, o.pose) for o in scene.objects]
    base = T_world_base(Pose2(0, 0, 0))
    memo: dict = {}
    qs = _shelf_configurations(robot, rng, 5) + [np.radians([0, -70, 140, -70, 0])]
    segments = [(a, b) for a in qs for b in qs]
    answers, arrangement = set(), objects
    for step in range(7):
        if step:  # one object moved at a time: the other obstacles stand where they were checked
            k = int(rng.integers(len(arrangement)))
            arrangement = arrangement[:k] + _moved(arrangement[k : k + 1], rng) + arrangement[k + 1 :]
        remembering = CollisionWorld(robot, base, scene.workspace, arrangement, segment_memo=memo)
        fresh = CollisionWorld(robot, base, scene.workspace, arrangement)
        for a, b in segments:
            expected = fresh.segment_free(a, b, 0.02)
            assert remembering.segment_free(a, b, 0.02) == expected
            answers.add(expected)
    assert answers == {True, False}
    # Every obstacle back where the free segments were found clear of it: nothing left to check.
    free = [
        (a, b) for a, b in segments if CollisionWorld(robot, base, scene.workspace, objects).segment_free(a, b, 0.02)
    ]
    again = CollisionWorld(robot, base, scene.workspace, objects, segment_memo=memo)
    assert free and all(again.segment_free(a, b, 0.02) for a, b in free) and again.checks == 0


def test_a_held_prism_keeps_the_robot_files_prism_margin_a_held_box_its_own(setup):
    """`motion.held_prism_clearance_m`: the fingers may turn a prism, so it is carried further from
    its neighbours than a box of the same footprint; a neighbour 15 mm ahead of both is inside a
    20 mm prism margin and outside the 5 mm one of the box."""
    scene, robot = setup
    q = horizontal_ik(robot.kinematics, np.array([0.70, 0.0, 1.06]))
    half = 0.033  # 6.6 cm square footprints centred in the gripper frame: their far face at x 0.733
    box = Box((2 * half, 2 * half, 0.22))
    prism = Prism(0.22, ((-half, -half), (half, -half), (half, half), (-half, half)))
    beside = ((Cylinder(0.033, 0.22), Pose2(0.70 + half + 0.015 + 0.033, 0.0, 0.0)),)
    motion = scene.robot.motion.model_copy(update={"held_prism_clearance_m": 0.02})
    worlds = MotionTimes.from_spec(
        dataclasses.replace(scene.robot, motion=motion), [Pose2(0, 0, 0)], scene.workspace
    ).worlds  # the robot file's margin, as the planner and the runtime build their worlds
    assert worlds.world(0, beside, (prism, np.eye(4))).check(q)
    assert not worlds.world(0, beside, (box, np.eye(4))).check(q)
    assert not worlds.world(0, (), (prism, np.eye(4))).check(q)  # the floor 2 cm below keeps the collision clearance
    same = MotionWorlds(robot, [Pose2(0, 0, 0)], scene.workspace, 0.005, 0.005)
    assert not same.world(0, beside, (prism, np.eye(4))).check(q)  # unset: the held clearance, 5 mm


def test_the_hand_folded_into_the_robots_own_body_collides(setup):
    """A joint-space path may fold the arm back into the torso or down onto the base: every
    configuration of a joint grid whose gripper frame lies 2 cm deep inside the torso box or the
    base cylinder (read from ario.urdf, found by forward kinematics alone) collides, with no board
    or object anywhere near; home, and home holding a bottle, do not."""
    scene, robot = setup
    far = T_world_base(Pose2(-5.0, 0.0, 0.0))  # the shelf 5 m in front of the robot
    world = CollisionWorld(robot, far, scene.workspace, [])
    held = CollisionWorld(robot, far, scene.workspace, [], held=(Cylinder(0.033, 0.22), np.eye(4)))

    def inside_body(p: np.ndarray, depth_m: float = 0.02) -> bool:
        torso = np.all(np.abs(p - np.array([-0.05, 0.0, 0.75])) < np.array([0.1, 0.15, 0.35]) - depth_m)
        base = np.hypot(p[0], p[1]) < 0.28 - depth_m and p[2] < 0.4 - depth_m
        return bool(torso or base)

    grid = [
        np.array([yaw, pitch, elbow, wrist, 0.0])
        for yaw in (0.0, np.radians(45.0))
        for pitch in np.radians(np.arange(-90.0, 91.0, 15.0))
        for elbow in np.radians(np.arange(-150.0, 151.0, 15.0))
        for wrist in np.radians(np.arange(-105.0, 106.0, 35.0))
    ]
    folded = [q for q in grid if inside_body(robot.forward(q)[:3, 3])]
    assert len(folded) >= 10
    assert all(world.check(q) for q in folded)
    home = np.radians([0, -70, 140, -70, 0])
    assert not world.check(home) and not held.check(home)


def test_a_held_object_keeps_its_carry_margin_through_free_space_and_a_prism_a_wider_one(setup):
    """A held object strays in the fingers while it is carried, so the motions planned through
    free space keep `held_clearance_m`; the straight moves out of and into its place keep the
    collision clearance, as the planner's reach and placements do. A prism, which the closing
    fingers may turn, keeps `held_prism_clearance_m` on a carry and `held_clearance_m` on the
    straight moves."""
    scene, robot = setup
    q = horizontal_ik(robot.kinematics, np.array([0.70, 0.0, 1.06]))
    half = 0.033
    bottle = Cylinder(half, 0.22)
    prism = Prism(0.22, ((-half, -half), (half, -half), (half, half), (-half, half)))
    beside = ((Cylinder(0.033, 0.22), Pose2(0.70 + half + 0.015 + 0.033, 0.0, 0.0)),)  # 15 mm ahead
    worlds = MotionWorlds(robot, [Pose2(0, 0, 0)], scene.workspace, 0.005, 0.02, held_prism_clearance_m=0.02)
    assert worlds.world(0, beside, (bottle, np.eye(4)), carry=True).check(q)  # 15 mm < 20 mm
    assert not worlds.world(0, beside, (bottle, np.eye(4)), carry=False).check(q)  # 15 mm > 5 mm
    assert worlds.world(0, beside, (prism, np.eye(4)), carry=True).check(q)
    assert worlds.held_margin_m((bottle, np.eye(4)), carry=False) == 0.005
    # on the straight moves a prism keeps the held clearance: 15 mm is clear of 10 mm, not of 20 mm
    straight = MotionWorlds(robot, [Pose2(0, 0, 0)], scene.workspace, 0.005, 0.01, held_prism_clearance_m=0.02)
    assert not straight.world(0, beside, (prism, np.eye(4)), carry=False).check(q)
    assert straight.world(0, beside, (prism, np.eye(4)), carry=True).check(q)
