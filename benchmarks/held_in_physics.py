"""How far a held object strays in MuJoCo from where the motion layer's collision model carries it.

The motion layer checks a grasped object as rigidly fixed in the gripper where the planner's model
puts it (`Approaches.held`: centred between the fingers, as it stood).
In MuJoCo the closing fingers move it, it slips under its weight and the arm's position servos lag
the commanded path. This runs each draw's plan (fixed times on motion-feasible edges, as the
runtime plans; the robot file's reveal rule) arm action by arm action in MuJoCo, from the start
candidate pose, no noise, and measures at every physics step of every motion with
an object in the hand the horizontal distance between the footprint the model carries (at the
commanded joint angles) and the footprint MuJoCo has: the centre's offset plus the yaw error times
the footprint's reach, an upper bound on how far any point of it strays. It prints the
distribution per motion and per shape class.

Run: `.venv/bin/python benchmarks/held_in_physics.py [--scenes a,...,i] [--first 0] [--trials 3]`.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.physics_world import PhysicsWorld  # noqa: E402
from bridge.sim_world import NO_NOISE  # noqa: E402
from motion.arm import segment_time_s  # noqa: E402
from motion.feasible_times import FeasibleFixedTimes  # noqa: E402
from motion.timing import MotionTimes  # noqa: E402
from tamp.actions import GraspPlace, GraspTarget, Move, PushAside  # noqa: E402
from tamp.benchmark import trial_scene  # noqa: E402
from tamp.geometry import Cylinder, footprint_reach_m  # noqa: E402
from tamp.planner import PlanOptions, fixed_times, plan_scene  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def _pose_of(data, body: int) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = data.xmat[body].reshape(3, 3)
    T[:3, 3] = data.xpos[body]
    return T


def _yaw(T: np.ndarray) -> float:
    return math.atan2(T[1, 0], T[0, 0])


class Measured(PhysicsWorld):
    """A physics world that compares, at every step, the held object with the model's."""

    def __init__(self, *args, **kwargs) -> None:
        self.carried: tuple[int, np.ndarray, float] | None = None  # object body, T_gripper_object, reach
        self.carried_kind = ""  # the held shape's class: box, cylinder or prism
        self.worst_m = 0.0
        super().__init__(*args, **kwargs)
        self._scratch = mujoco.MjData(self.model)
        self._gripper = self.model.body("gripper_link").id

    def commanded_gripper(self) -> np.ndarray:
        """The gripper's pose at the commanded joint angles (the arm where the plan puts it)."""
        self._scratch.qpos[:] = self.data.qpos
        self._scratch.qpos[self._arm_qadr] = self.q_commanded
        mujoco.mj_kinematics(self.model, self._scratch)
        return _pose_of(self._scratch, self._gripper)

    def deviation_m(self) -> float:
        body, T_go, reach = self.carried
        model = self.commanded_gripper() @ T_go
        actual = _pose_of(self.data, body)
        turn = abs((_yaw(actual) - _yaw(model) + math.pi) % (2 * math.pi) - math.pi)
        return float(math.hypot(*(actual[:2, 3] - model[:2, 3])) + reach * turn)

    def _run(self, duration_s, hits, each=None):
        def measured(t):
            if each is not None:
                each(t)
            if self.carried is not None and self.held is not None:
                self.worst_m = max(self.worst_m, self.deviation_m())

        super()._run(duration_s, hits, measured)


def carry(world: Measured, timer: MotionTimes, step, names: list[str], rows: list[dict]) -> bool:
    """One arm action as the executor sends it, with the deviation of the held object measured;
    False where the plan cannot go on open loop (no paths in the world as it now stands, or the
    fingers closed on nothing: the arm is left where it stopped)."""
    action, objects = step.action, step.objects
    paths, _ = timer.arm_plan(step.robot_pose, action, objects, hidden=step.hidden)
    if paths is None:
        return False
    g = world.scene.robot.gripper
    open_w = min(g.spread_max_m, timer.finger_gap_m(step.robot_pose, action, objects) or g.spread_max_m)
    world.gripper(0.0 if isinstance(action, PushAside) else open_w)
    for k, (name, path, _) in enumerate(paths):
        t, points = 0.0, [(path[0].tolist(), 0.0)]
        for a, b in zip(path[:-1], path[1:]):
            t += segment_time_s(a, b, timer.arm_limits)
            points.append((b.tolist(), t))
        world.worst_m = 0.0
        world.execute(points)
        if world.carried is not None and world.held is not None:
            rows.append({"motion": name, "shape": world.carried_kind, "deviation_m": world.worst_m})
        if name == "approach" and isinstance(action, (GraspPlace, GraspTarget)):
            world.gripper(0.0)
            j = action.obj if isinstance(action, GraspPlace) else len(objects) - 1
            shape, pose = objects[j]
            if world.held != names[j]:
                return False
            # The model's object once the fingers have closed: where it stood (they do not turn it).
            yaw = pose.yaw_rad
            T_wo = np.eye(4)
            T_wo[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
            T_wo[:3, 3] = [pose.x_m, pose.y_m, world.scene.workspace.min_m[2] + shape.height_m / 2]
            body = world._object_body[names[j]]
            # a disc's footprint does not turn with it
            reach = 0.0 if isinstance(shape, Cylinder) else footprint_reach_m(shape)
            world.carried = (body, np.linalg.inv(world.commanded_gripper()) @ T_wo, reach)
            world.carried_kind = type(shape).__name__.lower()
            rows.append({"motion": "closing", "shape": world.carried_kind, "deviation_m": world.deviation_m()})
        if name == "lower":
            after = paths[k + 1][2].finger_gap_m if k + 1 < len(paths) else None
            world.gripper(open_w if after is None else after)
            world.carried = None
    world.carried = None
    return True


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="a,b,c,d,e,f,g,h,i")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--trials", type=int, default=3)
    args = ap.parse_args()
    rows: list[dict] = []
    t0 = time.perf_counter()
    for name in args.scenes.split(","):
        base = load_scene(ROOT / f"configs/scenes/{name}.yaml")
        for trial in range(args.first, args.first + args.trials):
            scene = trial_scene(base, trial, 0, "search")
            problem = build_problem(scene)
            timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
            # Fixed times on motion-feasible edges, as the runtime plans: every step has its paths.
            plan = plan_scene(
                scene,
                PlanOptions("proposed", "fixed", 60, 20, 0, max_expansions=3000, view_while_holding=False),
                timer=FeasibleFixedTimes(fixed_times(scene.robot), timer),
                problem=problem,
            )
            steps = plan.steps + plan.grasp_steps
            start = problem.robot_poses.poses[problem.robot_poses.start]
            world = Measured(scene, timer.robot, np.random.default_rng(trial), NO_NOISE, start=start)
            names = [o.id for o in scene.objects] + ["target"]
            before = len(rows)
            for step in steps:
                if isinstance(step.action, Move):
                    p = problem.robot_poses.poses[step.action.to_pose]
                    world.goto([(p.x_m, p.y_m, p.yaw_rad)])  # waypoints in radians
                elif isinstance(step.action, (GraspPlace, GraspTarget, PushAside)):
                    if not carry(world, timer, step, names, rows):
                        break
            print(f"{name} {trial}: {len(rows) - before} measured motions, world collisions {world.collisions}")
    print(f"\n{len(rows)} measurements in {time.perf_counter() - t0:.0f} s")
    groups = [(motion, None) for motion in sorted({r["motion"] for r in rows})]
    groups += [("all motions", kind) for kind in sorted({r["shape"] for r in rows})]
    for motion, kind in groups:
        d = sorted(
            r["deviation_m"] * 1000 for r in rows if kind == r["shape"] or (kind is None and r["motion"] == motion)
        )
        p95 = d[min(len(d) - 1, int(0.95 * len(d)))]
        label = motion if kind is None else f"{kind}, {motion}"
        print(f"{label:28} n={len(d):3}  median {statistics.median(d):5.1f} mm  p95 {p95:5.1f}  max {d[-1]:5.1f} mm")


if __name__ == "__main__":
    main()
