"""The motions of an arm action, as the motion layer times and plans them: grasp and place (nine
motions), place of a held object, push aside (six), grasp of the target (five). Each is (name,
joint start, joint goal, (obstacles, held object[, straddled]), whether it moves in free space)."""

from __future__ import annotations

import math

import numpy as np

from motion.approach import Approaches
from tamp.actions import Action, GraspPlace, GraspTarget, Place, PushAside
from tamp.geometry import Pose2, Shape

Objects = tuple[tuple[Shape, Pose2], ...]


def moved_object(action: Action, objects: Objects) -> int:
    """The index of the object an arm action moves: the grasp planner puts the target last."""
    return len(tuple(objects)) - 1 if isinstance(action, GraspTarget) else action.obj


def action_script(
    approaches: Approaches, home: np.ndarray, lift_m: float, robot_pose: int, action: Action, objects: Objects
):
    """The motions of an arm action, None where a configuration it needs has no IK."""
    objects = tuple(objects)
    j = moved_object(action, objects)
    shape, pose = objects[j]
    others = objects[:j] + objects[j + 1 :]
    pre, grasp = approaches.approach(robot_pose, shape, pose)
    pre_up, grasp_up = approaches.approach(robot_pose, shape, pose, lift_m)
    if pre is None or grasp is None or pre_up is None or grasp_up is None:
        return None
    if isinstance(action, (GraspPlace, GraspTarget)) and not approaches.grasp_holds(robot_pose, shape, pose):
        return None  # the fingers would close in front of it
    held = approaches.held(shape, pose, robot_pose)
    if isinstance(action, (GraspPlace, Place)):
        # The object stays where the grasp took it in the hand, however the place's yaw is rounded:
        # a box grasped across a corner sits deeper in the fingers than one grasped at a face.
        shift = approaches.grasp_shift(robot_pose, shape, pose)[1]
        place_pre, place_q = approaches.approach(robot_pose, shape, action.place, shift_m=shift)
        place_pre_up, place_up = approaches.approach(robot_pose, shape, action.place, lift_m, shift_m=shift)
        if place_pre is None or place_q is None or place_pre_up is None or place_up is None:
            return None
        placed = others + ((shape, action.place),)
        held_place = approaches.held(shape, action.place, robot_pose, shift_m=shift)
        # The object is lifted straight up off the floor before it moves and lowered straight
        # down at the end: those two short segments sweep only its own volume.
        grasp_part = [
            ("home to pre-grasp", home, pre, (objects, None), True),
            ("approach", pre, grasp, (others, None, ((shape, pose),)), False),
            ("lift", grasp, grasp_up, (others, None), False),
            ("retreat with object", grasp_up, pre_up, (others, held), False),
        ]
        if isinstance(action, Place):
            grasp_part = []  # held since the grasp planner began: it waits at home with the object
        start = pre_up if grasp_part else home
        return grasp_part + [
            ("to pre-place", start, place_pre_up, (others, held), True),
            ("approach to place", place_pre_up, place_up, (others, held_place), False),
            ("lower", place_up, place_q, (others, None), False),
            ("retreat", place_q, place_pre, (others, None, ((shape, action.place),)), False),
            ("home", place_pre, home, (placed, None), True),
        ]
    if isinstance(action, PushAside):
        # The gripper enters beside the object on the side it pushes from, then the shoulder
        # yaw sweeps the arc; the object moves with it, so the sweep checks the others only.
        side = approaches.push_side(robot_pose, shape, pose, action.direction)
        if side is None:
            return None
        pre_side, start_q, gap_rad = side
        end_q = start_q.copy()
        # The hand starts a gap short of the object: sweep the gap, then the push itself.
        end_q[0] += action.direction * (math.radians(action.angle_deg) + gap_rad)
        # At the end it backs off to where a push of the object as it now stands would start
        # (its yaw has not turned with the arc, so that is not simply the gap back), then
        # retreats radially past the object's side.
        end_side = approaches.push_side(robot_pose, shape, action.to, action.direction)
        if end_side is None:
            return None
        back, off_q, _ = end_side
        if action.direction * (off_q[0] - end_q[0]) > 0:
            off_q = end_q.copy()  # already clear where the push ended
            back = back.copy()
            back[0] = off_q[0]
        pushed = others + ((shape, action.to),)
        return [
            ("home to pre-push", home, pre_side, (objects, None), True),
            ("approach", pre_side, start_q, (objects, None), False),
            ("push arc", start_q, end_q, (others, None), False),
            ("back off", end_q, off_q, (others, None), False),
            ("retreat", off_q, back, (pushed, None), False),
            ("home", back, home, (pushed, None), True),
        ]
    return [
        ("home to pre-grasp", home, pre, (objects, None), True),
        ("approach", pre, grasp, (others, None, ((shape, pose),)), False),
        ("lift", grasp, grasp_up, (others, None), False),
        ("retreat with target", grasp_up, pre_up, (others, held), False),
        ("home", pre_up, home, (others, held), True),
    ]
