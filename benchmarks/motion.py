"""Motion-layer numbers: collision checks per second, arm and base planning times, and the
planner with motion-planned times against fixed times on the nine scenes and on `configs/cells`
(a narrow fridge, a deep cupboard, a 3 cm target).

Run: `.venv/bin/python benchmarks/motion.py [LIMIT_S]`.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from motion.arm import plan_joint_path  # noqa: E402
from motion.base import plan_base_path  # noqa: E402
from motion.collision import CollisionWorld  # noqa: E402
from motion.robot import horizontal_ik  # noqa: E402
from motion.timing import MotionTimes  # noqa: E402
from tamp.geometry import Pose2  # noqa: E402
from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.visibility import T_world_base  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def main() -> None:
    limit = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    scene = load_scene(ROOT / "configs/scenes/h.yaml")
    problem = build_problem(scene)
    timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
    robot = timer.robot
    world = CollisionWorld(robot, T_world_base(Pose2(0, 0, 0)), scene.workspace, problem.objects())
    rng = np.random.default_rng(0)
    lo, hi = np.array(robot.kinematics.lower_rad), np.array(robot.kinematics.upper_rad)
    qs = rng.uniform(lo, hi, size=(20000, 5))
    t0 = time.perf_counter()
    hits = sum(world.check(q) for q in qs)
    dt = time.perf_counter() - t0
    print(
        f"collision checks: {len(qs) / dt:,.0f} per second ({dt / len(qs) * 1e6:.1f} us each, "
        f"{len(world.geom_model.collisionPairs)} pairs, {hits / len(qs):.0%} in collision)"
    )

    arm_times, straight = [], 0
    home = timer.home
    for k in range(40):
        p = np.array([rng.uniform(0.55, 0.6), rng.uniform(-0.25, 0.25), rng.uniform(1.0, 1.12)])
        goal = horizontal_ik(robot.kinematics, p)
        if goal is None or world.check(goal):
            continue
        t0 = time.perf_counter()
        path = plan_joint_path(world.check, home, goal, timer.arm_limits, seed=k)
        arm_times.append(time.perf_counter() - t0)
        straight += path is not None and len(path) == 2
    print(
        f"arm planning home -> pre-grasp: median {statistics.median(arm_times) * 1e3:.1f} ms over {len(arm_times)} "
        f"queries ({straight} straight, the rest OMPL RRTConnect)"
    )
    base_times = []
    poses = problem.robot_poses.poses
    for k in range(30):
        a, b = poses[k % 3], poses[(k + 1) % 3]
        t0 = time.perf_counter()
        plan_base_path(a, b, scene.workspace, timer.base_limits, seed=k)
        base_times.append(time.perf_counter() - t0)
    print(f"base planning between candidates: median {statistics.median(base_times) * 1e3:.2f} ms")

    print(f"\nplanner, proposed, time limit {limit:g} s: motion-planned times against the thesis's fixed times")
    print(
        f"{'scene':13} {'ok':3} {'plan s':>7} {'E[T] s':>8} {'generated':>9} {'motion plans':>12} {'share':>6} | "
        f"{'fixed: ok':9} {'plan s':>7} {'E[T] s':>8} same actions"
    )
    shares, times = [], []
    # the nine shipped scenes, then cells of other sizes and a smaller target no rule was tuned on
    paths = sorted((ROOT / "configs/scenes").glob("*.yaml")) + sorted((ROOT / "configs/cells").glob("*.yaml"))
    for path in paths:
        scene = load_scene(path)
        problem = build_problem(scene)
        timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
        m = plan_scene(scene, PlanOptions(times="motion", time_limit_s=limit), timer=timer, problem=problem)
        f = plan_scene(scene, PlanOptions(times="fixed", time_limit_s=limit), problem=problem)
        s = m.stats
        share = s["motion_plans"] / max(1, s["nodes_generated"])
        shares.append(share)
        times.append(s["planning_time_s"])
        same = [(a.type, a.object) for a in m.actions] == [(a.type, a.object) for a in f.actions]
        em = f"{m.expected_time_s:8.1f}" if m.success else f"{'-':>8}"
        ef = f"{f.expected_time_s:8.1f}" if f.success else f"{'-':>8}"
        print(
            f"{scene.name:13} {'yes' if m.success else 'no':3} {s['planning_time_s']:7.2f} {em} "
            f"{s['nodes_generated']:9d} {s['motion_plans']:12d} {share:6.1%} | {'yes' if f.success else 'no':9} "
            f"{f.stats['planning_time_s']:7.2f} {ef} {'yes' if same else 'no'}",
            flush=True,
        )
    print(
        f"median planning time with motion times {statistics.median(times):.2f} s; median share of generated edges "
        f"motion-planned {statistics.median(shares):.1%}"
    )


if __name__ == "__main__":
    main()
