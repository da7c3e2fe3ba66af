"""The closed loop on the simulated robot over loopback zenoh: scenes x seeded re-placements,
noise on; plus command round-trip latency and a 640x480 cloud stream at 10 Hz.

Run: .venv/bin/python benchmarks/closed_loop.py [--trials 10] [--out docs/closed-loop.md] [--record DIR]
Each trial: `tamp sim-driver` in its own process on its own port with the trial's scene (the
thesis's re-placement, drawn again while the target is out of the gripper's reach even with the
shelf cleared: benchmark.redraw_until), the runtime in this process. Reports success, robot time to
find and to hold the target against the first plan's expectation, and re-plans.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import zenoh  # noqa: E402

from bridge.config import free_port, loopback  # noqa: E402
from bridge.driver_client import sim_clock, sim_driver_argv, wait_for_child_driver  # noqa: E402
from bridge.recording import RunRecording  # noqa: E402
from bridge.runtime import Runtime, RuntimeOptions  # noqa: E402
from bridge.schema import Keys, decode_cloud, dumps, encode_cloud  # noqa: E402
from motion.feasible_times import graspable_when_cleared  # noqa: E402
from motion.reach import CoalReach  # noqa: E402
from tamp.benchmark import redraw_until  # noqa: E402
from tamp.placement import PlacementFailed  # noqa: E402
from tamp.planner import solvable_knowing_target, stuck_truth  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.random_cells import suite_scene  # noqa: E402
from tamp.robot_file import load_robot  # noqa: E402
from tamp.world import load_scene, scene_to_dict  # noqa: E402

KEYS = Keys()


def _start_driver(scene_path: Path, port: int, speed: float, seed: int, physics: str = "kinematic") -> subprocess.Popen:
    return subprocess.Popen(
        sim_driver_argv(scene_path, speed, port, "--seed", str(seed), "--physics", physics), stderr=subprocess.DEVNULL
    )


def run_trial(
    scene,
    trial: int,
    tmp: Path,
    time_limit_s: float,
    max_steps: int = 30,
    record_dir: Path | None = None,
    physics: str = "kinematic",
    held_clearance_m: float | None = None,
    max_expansions: int | None = None,
    side_poses_m: float | None = None,
) -> dict:
    """One draw, closed loop; with `physics="mujoco"` a run succeeds only when MuJoCo's fingers
    hold the target off the floor at the end, nothing toppled and nothing collided.
    `held_clearance_m`: the runtime's robot file with this `motion.held_clearance_m`.
    `max_expansions`: the node budget of each planning call's searches (`PlanOptions`).
    `side_poses_m`: the runtime plans with robot pose candidates this far beside the cell; the
    draw is the robot file's, so runs with and without them face the same arrangements."""
    placed = redraw_until(scene, trial, 0, graspable_when_cleared)
    if side_poses_m is not None:
        placed = placed.with_side_poses(side_poses_m)
    no_solution = _no_solution(placed)
    path = tmp / f"{scene.name}-{trial}.yaml"
    data = scene_to_dict(placed)
    data["robot"] = str(scene.robot.source)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    port = free_port()
    proc = _start_driver(path, port, 50.0, trial, physics)
    start = time.perf_counter()
    recording = RunRecording(record_dir / f"{scene.name}-{trial}.mcap") if record_dir is not None else None
    try:
        with zenoh.open(loopback(connect_port=port)) as session:
            wait_for_child_driver(session, KEYS, proc)
            rt = Runtime(
                session,
                KEYS,
                placed if held_clearance_m is None else _with_held_clearance(placed, held_clearance_m),
                RuntimeOptions().replace(
                    time_limit_s=time_limit_s, seed=trial, max_steps=max_steps, max_expansions=max_expansions
                ),
                clock=sim_clock(session, KEYS),
                recording=recording,
            )
            r = rt.run()
            truth = _truth(session)
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()  # a driver that does not stop when asked must not end the benchmark
            proc.wait(10)
        if recording is not None:
            recording.close()
    held = truth is not None and truth.get("held") == "target" and (truth.get("held_height_m") or 0.0) > 0.005
    clean = truth is not None and not truth.get("toppled") and not truth.get("collisions")
    success = r.success and (physics == "kinematic" or (held and clean))
    reason = (
        r.reason
        if not r.success or success
        else f"the runtime reports the target held; the truth: held {truth and truth.get('held')}, "
        f"toppled {truth and truth.get('toppled')}, collisions {truth and truth.get('collisions')}"
    )
    return {
        "scene": scene.name,
        "trial": trial,
        "physics": physics,
        "success": success,
        "reason": reason,
        "found_s": r.found_s,
        "grasped_s": r.grasped_s,
        "expected_found_s": r.expected_found_s,
        "replans": r.replans,
        "wall_s": time.perf_counter() - start,
        "collisions": truth.get("collisions", []) if truth else None,
        "toppled": truth.get("toppled", []) if truth else None,
        "no_solution": no_solution,
    }


PROOF_NODES = 3000
"""Node budget of each exhaustive search that may prove a draw has no plan: a proof takes tens to
hundreds of nodes; a draw that has a plan may take more than the budget (unproven, run as any)."""


def _no_solution(placed) -> str | None:
    """Why the planner's model has no plan on the true arrangement, if it has none: only what it
    can never move keeps the target hidden (`tamp.planner.stuck_truth`), or no plan of the model's
    actions reveals and grasps it even told where it stands (`tamp.planner.solvable_knowing_target`).
    A statement about the model: the closed loop may still grasp the target."""
    if stuck_truth(placed).target_hidden:
        return "hidden only by objects no robot pose can grasp or push"
    if solvable_knowing_target(placed, PROOF_NODES) is False:
        # the runtime plans with coal's exact reach where the corridor's leaves nothing to do
        coal = CoalReach.from_spec(placed.robot, build_problem(placed).robot_poses.poses, placed.workspace)
        if solvable_knowing_target(placed, PROOF_NODES, coal) is False:
            return "no plan of the model's actions reveals and grasps it, even told where it stands"
    return None


def _with_held_clearance(scene, held_clearance_m: float):
    motion = scene.robot.motion.model_copy(update={"held_clearance_m": held_clearance_m})
    return dataclasses.replace(scene, robot=dataclasses.replace(scene.robot, motion=motion))


def _truth(session) -> dict | None:
    """The simulated driver's true world (its collision log included)."""
    for reply in session.get(KEYS.sim_truth, timeout=5.0):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    return None


def latency(n: int = 200) -> tuple[float, float]:
    """Round trip of a stop command (answered at once) on loopback, ms: p50, p99."""
    port = free_port()
    proc = _start_driver(ROOT / "configs/scenes/a.yaml", port, 50.0, 0)
    try:
        with zenoh.open(loopback(connect_port=port)) as s:
            deadline = time.time() + 30
            while time.time() < deadline and not list(s.liveliness().get(KEYS.driver_token, timeout=1.0)):
                time.sleep(0.2)
            times = []
            for k in range(n):
                t = time.perf_counter()
                list(s.get(KEYS.stop, payload=dumps({"id": f"lat-{k}"}), timeout=5.0))
                times.append((time.perf_counter() - t) * 1000)
    finally:
        proc.terminate()
        proc.wait(10)
    return float(np.percentile(times, 50)), float(np.percentile(times, 99))


def cloud_stream(seconds: float = 10.0, rate_hz: float = 10.0) -> tuple[int, int, int]:
    """Organised 640x480 clouds published at 10 Hz between two sessions: sent, received, in order."""
    port = free_port()
    pts = np.random.default_rng(0).random((480, 640, 3)).astype(np.float32)
    rgb = np.zeros((480, 640, 3), dtype=np.uint8)
    received: list[int] = []
    with zenoh.open(loopback(listen_port=port)) as pub_s, zenoh.open(loopback(connect_port=port)) as sub_s:
        sub = sub_s.declare_subscriber(
            KEYS.head_points, lambda smp: received.append(decode_cloud(bytes(smp.payload.to_bytes()))[0])
        )
        pub = pub_s.declare_publisher(KEYS.head_points)
        time.sleep(1.0)
        n = int(seconds * rate_hz)
        t0 = time.perf_counter()
        for k in range(n):
            pub.put(encode_cloud(k, "head", pts, rgb))
            time.sleep(max(0.0, t0 + (k + 1) / rate_hz - time.perf_counter()))
        time.sleep(1.0)
        sub.undeclare()
    return n, len(received), int(received == sorted(received))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument(
        "--first", type=int, default=0, help="the first draw: 10 runs draws 10-19, which no rule was tuned on"
    )
    ap.add_argument(
        "--physics", choices=("kinematic", "mujoco"), default="kinematic", help="the simulated driver's world"
    )
    ap.add_argument("--scenes", default="a,b,c,d,e,f,g,h,i")
    ap.add_argument(
        "--suite",
        choices=("shipped", "random"),
        default="shipped",
        help="the shipped scenes' draws, or the generalisation suite's random cells (tamp.random_cells)",
    )
    ap.add_argument("--seed", type=int, default=0, help="the random suite's seed")
    ap.add_argument("--time-limit", type=float, default=30.0, help="per planning call, s")
    ap.add_argument("--max-steps", type=int, default=20, help="actions per run before it gives up")
    ap.add_argument(
        "--max-expansions",
        type=int,
        default=None,
        help="node budget of each planning call's searches: with a time limit they do not reach, "
        "the runs plan the same however busy the machine is",
    )
    ap.add_argument("--out", default=None)
    ap.add_argument(
        "--held-clearance",
        type=float,
        default=None,
        help="the runtime plans with this held object's margin, m (robot file motion.held_clearance_m)",
    )
    ap.add_argument(
        "--side-poses",
        type=float,
        default=None,
        help="plan with two more robot pose candidates this far beyond the cell's side boards, m "
        "(robot file planning.side_pose_offset_m; default the robot file's)",
    )
    ap.add_argument(
        "--record",
        type=Path,
        default=None,
        help="keep each trial's MCAP recording in this folder (tamp replan reads them)",
    )
    args = ap.parse_args()
    if args.suite == "random":
        robot = load_robot(ROOT / "configs/robots/ario.yaml")
        trials = range(args.first, args.first + args.trials)
        groups = {"random": [(suite_scene(robot, k, args.seed), k) for k in trials]}
    else:
        groups = {
            name: [
                (load_scene(ROOT / "configs/scenes" / f"{name}.yaml"), k)
                for k in range(args.first, args.first + args.trials)
            ]
            for name in args.scenes.split(",")
        }
    rows, undrawn = [], []
    with tempfile.TemporaryDirectory() as d:
        for name, draws in groups.items():
            for scene, trial in draws:
                try:
                    row = run_trial(
                        scene,
                        trial,
                        Path(d),
                        args.time_limit,
                        args.max_steps,
                        args.record,
                        args.physics,
                        args.held_clearance,
                        args.max_expansions,
                        args.side_poses,
                    )
                except PlacementFailed as exc:  # the scene admits no arrangement the benchmark accepts
                    undrawn.append(f"- {scene.name} trial {trial}: {exc}")
                    print(json.dumps({"scene": scene.name, "trial": trial, "undrawn": str(exc)}), file=sys.stderr)
                    continue
                rows.append({**row, "group": name})
                print(json.dumps(row), file=sys.stderr, flush=True)
    ok = [r for r in rows if r["success"]]
    p50, p99 = latency()
    sent, got, ordered = cloud_stream()
    lines = [
        "| scene | grasped | found, robot s (median) | first plan expected, s (median) | held, robot s (median) | "
        "re-plans (median) |",
        "|---|---|---|---|---|---|",
    ]
    for name in groups:
        rs = [r for r in rows if r["group"] == name]
        good = [r for r in rs if r["success"]]
        med = lambda k: f"{np.median([r[k] for r in good if r[k] is not None]):.1f}" if good else "-"  # noqa: E731
        lines.append(
            f"| {name} | {len(good)}/{len(rs)} | {med('found_s')} | {med('expected_found_s')} | {med('grasped_s')} | "
            f"{med('replans')} |"
        )
    lines.append(f"| all | {len(ok)}/{len(rows)} ({100 * len(ok) / max(1, len(rows)):.0f}%) | | | | |")
    walls = [r["wall_s"] for r in rows]
    lines.append(
        f"\nWorld: {args.physics}; draws {args.first}-{args.first + args.trials - 1}; "
        + ("" if args.held_clearance is None else f"held objects planned {args.held_clearance * 1000:g} mm clear; ")
        + ("" if args.side_poses is None else f"robot pose candidates {args.side_poses:g} m beside the cell; ")
        + ("" if args.max_expansions is None else f"{args.max_expansions} nodes per search; ")
        + "wall clock per run median "
        f"{np.median(walls):.0f} s, "
        f"longest {max(walls):.0f} s. Objects toppled: {sum(len(r['toppled'] or []) for r in rows)}."
    )
    hits = [(r["scene"], r["trial"], c) for r in rows for c in (r["collisions"] or [])]
    unknown = sum(r["collisions"] is None for r in rows)
    text = (
        "\n".join(lines)
        + f"\n\nCommand round trip on loopback (stop, 200 queries): p50 {p50:.2f} ms, p99 {p99:.2f} ms.\n"
    )
    order = "in order" if ordered else "OUT OF ORDER"
    text += f"640x480 XYZRGB clouds (4.9 MB each) at 10 Hz for 10 s: {got}/{sent} received, {order}.\n"
    text += (
        "\nArm commands that collided in the simulator's true world (coal, no clearance; the hand on an object is "
        "manipulation): "
        f"{len(hits)} in {len(rows)} runs" + (f" ({unknown} runs not reported)" if unknown else "") + ".\n"
    )
    text += "".join(f"- {s} trial {t}: {c}\n" for s, t, c in hits)
    if undrawn:
        text += (
            "\nDraws with no arrangement the benchmark accepts (not run, counted apart):\n" + "\n".join(undrawn) + "\n"
        )
    solvable = [r for r in rows if not r["no_solution"]]
    proven = [r for r in rows if r["no_solution"]]
    text += (
        f"\nDraws the planner's model has no plan for on the true arrangement (only objects no robot pose can grasp "
        f"or push hide the target, `tamp.planner.stuck_truth`, or no plan reveals and grasps it even told where it "
        f"stands, `tamp.planner.solvable_knowing_target`): {len(proven)} of {len(rows)}, of which the closed loop "
        f"grasps {sum(r['success'] for r in proven)} all the same (the detector sees more of a target than the "
        f"model's reveal rule counts, or the objects as perceived can be moved); of the others "
        f"{sum(r['success'] for r in solvable)}/{len(solvable)} succeed.\n"
    )
    fails = [
        f"- {r['scene']} trial {r['trial']}"
        + (f" (no solution: {r['no_solution']})" if r["no_solution"] else "")
        + f": {r['reason']}"
        for r in rows
        if not r["success"]
    ]
    if fails:
        text += "\nFailures:\n" + "\n".join(fails) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
