"""Whether closing fingers turn a box, in MuJoCo: the grasp rule the planner keeps, measured.

The thesis lets a parallel gripper turn a grasped box to its narrow side (3.5.1, `squeeze`), and
opens the fingers only to that turned width. This grasps boxes of several sizes standing at
several yaws to the approach in scene a's cell, from the start pose, and places them 12 cm aside
with the motion layer's own paths, twice: the fingers opened to the turned width + 2 clearances
(the thesis), and to the width as the box stands where the planner's rule (`ArmGeometry.grasp`)
admits the grasp. For
each it prints how far the approach moved the box before the fingers closed, the box's yaw to the
gripper once closed against what the rule predicts, and how far from the planned place it landed.

With `--shape snack` it grasps scene e's snack, a four-sided prism whose faces are not parallel,
at twelve yaws instead, as-standing only, and prints how far the closing fingers turned it (the
motion layer holds every object as it stood).

Run: `.venv/bin/python benchmarks/grasp_in_physics.py [--shape box|snack]`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import statistics
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.physics_world import PhysicsWorld  # noqa: E402
from bridge.sim_world import NO_NOISE  # noqa: E402
from motion.arm import segment_time_s  # noqa: E402
from motion.robot import RobotModel  # noqa: E402
from motion.timing import MotionTimes  # noqa: E402
from tamp.actions import GraspPlace  # noqa: E402
from tamp.geometry import Box, Pose2, Shape, canonical_pose  # noqa: E402
from tamp.manipulation import ArmGeometry, squeeze, width_across  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.world import load_scene  # noqa: E402

SIZES_M = ((0.06, 0.08), (0.07, 0.09), (0.08, 0.10), (0.05, 0.10))
REL_YAWS_DEG = (0.0, 20.0, 45.0, 70.0)
PLACES_XY = ((0.72, 0.12), (0.72, -0.12), (0.70, 0.10), (0.74, 0.14))


def _trial(scene, problem, timer, shape: Shape, rel_deg: float, opening: str) -> str:
    robot_pose = problem.robot_poses.start
    at = Pose2(0.76, 0.0, 0.0)
    approach = math.degrees(timer.approaches.approach_yaw_rad(robot_pose, at))
    pose = canonical_pose(at.x_m, at.y_m, approach + rel_deg)
    box = dataclasses.replace(scene.objects[0], id="box", shape=shape, pose=pose)
    objects = ((shape, pose),)
    action = None
    for x, y in PLACES_XY:  # the first placement the motion layer has paths for
        turn = math.degrees(timer.approaches.approach_yaw_rad(robot_pose, Pose2(x, y, 0.0))) - approach
        candidate = GraspPlace(0, canonical_pose(x, y, pose.yaw_deg + turn))
        if timer.evaluate(robot_pose, candidate, objects) is not None:
            action = candidate
            break
    if action is None:
        return "no paths"
    paths = timer.arm_paths(robot_pose, action, objects)
    world_scene = dataclasses.replace(scene, objects=(box,))
    world = PhysicsWorld(
        world_scene,
        RobotModel(world_scene.robot.urdf_path, world_scene.robot.arm.joints),
        np.random.default_rng(0),
        NO_NOISE,
        start=problem.robot_poses.poses[robot_pose],
    )
    spread = scene.robot.gripper.spread_max_m
    turned = squeeze(shape, rel_deg)
    width = width_across(shape, turned if opening == "thesis" else rel_deg)
    open_m = min(spread, width + 2 * timer.clearance_m)
    world.gripper(open_m)
    closed = None
    for name, path, _ in paths:
        t, points = 0.0, [(path[0].tolist(), 0.0)]
        for a, b in zip(path[:-1], path[1:]):
            t += segment_time_s(a, b, timer.arm_limits)
            points.append((b.tolist(), t))
        world.execute(points)
        if name == "approach":
            world.gripper(0.0)
            closed = world.objects["box"][1]
            if world.held is None:
                break
        if name == "lower":
            world.gripper(open_m)
    moved_mm = 1000 * math.hypot(closed.x_m - pose.x_m, closed.y_m - pose.y_m)
    yaw_closed = (closed.yaw_deg - approach) % 180.0
    predicted = turned if opening == "thesis" else rel_deg
    end = world.objects["box"][1]
    landed_mm = 1000 * math.hypot(end.x_m - action.place.x_m, end.y_m - action.place.y_m)
    held = "held" if closed is not None and world.held is None and landed_mm < 60 else "lost"
    if not isinstance(shape, Box):  # no half-turn symmetry: the signed turn in the fingers
        turn = (closed.yaw_deg - pose.yaw_deg + 180.0) % 360.0 - 180.0
        return (
            f"opened {open_m * 100:4.1f} cm, moved {moved_mm:3.0f} mm by the approach, turned {turn:+4.0f} deg "
            f"by the fingers, landed {landed_mm:3.0f} mm off ({held})"
        )
    return (
        f"opened {open_m * 100:4.1f} cm, moved {moved_mm:3.0f} mm by the approach, yaw to the gripper "
        f"{yaw_closed:3.0f} (rule {predicted % 180:3.0f}), landed {landed_mm:3.0f} mm off ({held})"
    )


def _snack(scene, problem, timer, arm) -> None:
    """Scene e's snack at twelve yaws to the approach, as-standing grasps."""
    snack = load_scene(ROOT / "configs/scenes/e.yaml").objects[0].shape
    robot = problem.robot_poses.poses[problem.robot_poses.start]
    approach = arm.approach_yaw_deg(robot, 0.76, 0.0)
    turns = []
    for rel in range(0, 360, 30):
        across = width_across(snack, rel)
        if arm.grasp(robot, snack, Pose2(0.76, 0.0, approach + rel)) is None:
            print(f"snack at {rel:3d} deg: {across * 100:.1f} cm across, refused")
            continue
        line = _trial(scene, problem, timer, snack, float(rel), "as standing")
        print(f"snack at {rel:3d} deg: {across * 100:.1f} cm across, {line}", flush=True)
        if "turned" in line:
            turns.append(abs(float(line.split("turned")[1].split("deg")[0])))
    if turns:
        print(f"turned by the fingers: median {statistics.median(turns):.0f} deg, most {max(turns):.0f} deg")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--shape", choices=("box", "snack"), default="box")
    args = ap.parse_args()
    scene = load_scene(ROOT / "configs/scenes/a.yaml")
    problem = build_problem(scene)
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, 0)
    arm = ArmGeometry.from_spec(scene.robot)
    if args.shape == "snack":
        _snack(scene, problem, timer, arm)
        return
    landed: dict[str, list[float]] = {"thesis": [], "as standing": []}
    for size in SIZES_M:
        for rel in REL_YAWS_DEG:
            shape = Box((*size, 0.12))
            across = width_across(shape, rel)
            robot = problem.robot_poses.poses[problem.robot_poses.start]
            approach = arm.approach_yaw_deg(robot, 0.76, 0.0)
            for opening in landed:
                if opening == "as standing" and arm.grasp(robot, shape, Pose2(0.76, 0.0, approach + rel)) is None:
                    print(f"{size} at {rel:2.0f} deg, {opening:11}: {across * 100:.1f} cm across, refused")
                    continue
                line = _trial(scene, problem, timer, shape, rel, opening)
                print(f"{size} at {rel:2.0f} deg, {opening:11}: {line}")
                if "landed" in line:
                    landed[opening].append(float(line.split("landed")[1].split("mm")[0]))
    for opening, values in landed.items():
        if values:
            print(f"{opening}: median landing error {statistics.median(values):.0f} mm, max {max(values):.0f} mm")


if __name__ == "__main__":
    main()
