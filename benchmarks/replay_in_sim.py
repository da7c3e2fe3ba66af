"""One planning call of a recorded run, executed in the simulator with the true world set to
the planner's model: collisions here are planner / simulator mismatches, not perception error.

Run: .venv/bin/python benchmarks/replay_in_sim.py LOG.mcap PLAN_INDEX
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.replan import replan  # noqa: E402
from bridge.sim_world import NO_NOISE, SimWorld  # noqa: E402
from motion.robot import RobotModel  # noqa: E402
from motion.timing import MotionTimes  # noqa: E402


def main(log: str, index: int) -> None:
    r = replan(log, plan_index=index)
    plan, scene = r.plan, r.problem.scene
    steps = plan.grasp_steps or plan.steps
    print(
        "plan:",
        [(s.robot_pose, s.action.kind, getattr(s.action, "obj", None)) for s in steps],
        "| same as recorded:",
        r.matches,
    )
    poses = r.problem.robot_poses.poses
    world = SimWorld(
        scene, RobotModel(scene.robot.urdf_path, scene.robot.arm.joints), np.random.default_rng(0), NO_NOISE
    )
    timer = MotionTimes.from_spec(scene.robot, poses, scene.workspace, 0)
    ids = [o.id for o in scene.objects] + ["target"]
    for step in steps:
        robot_pose, action, objects, hidden = step.robot_pose, step.action, step.objects, step.hidden
        if action.kind == "move":
            continue
        world.base = world.odom = poses[robot_pose]
        world.objects = {ids[k]: (s, p) for k, (s, p) in enumerate(objects)}
        world.objects.setdefault("target", (scene.target.shape, scene.target.pose))
        paths, failed = timer.arm_plan(robot_pose, action, objects, hidden=hidden)
        if paths is None:
            print(f"{action}: infeasible ({failed})")
            continue
        gap = timer.finger_gap_m(robot_pose, action, objects) or scene.robot.gripper.spread_max_m
        world.gripper(0.0 if action.kind == "push_aside" else gap)
        n0 = len(world.collisions)
        for name, path, _ in paths:
            world.execute([(list(q), 0.1 * k) for k, q in enumerate(path)])
            if name == "approach" and action.kind in ("grasp_place", "grasp_target"):
                world.gripper(0.0)
            if name == "lower":
                world.gripper(gap)
        if action.kind == "push_aside":
            world.gripper(gap)
        print(f"{action.kind} {getattr(action, 'obj', '')}: {world.collisions[n0:] or 'no collision'}")
    print("held at the end:", world.held)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
