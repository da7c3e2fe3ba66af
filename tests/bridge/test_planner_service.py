"""Planning as a service: worker processes answer `tamp/plan`; `tamp bench --via zenoh` uses them all."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
import zenoh

from bridge.config import free_port, loopback
from bridge.planner_service import plan_request, remote_plan, workers
from tamp.planner import PlanOptions, plan_scene
from tamp.world import load_scene, scene_to_dict
from tests.conftest import BUDGET, ROOT, SAFETY_S


def _scene_data(name: str) -> dict:
    data = scene_to_dict(load_scene(ROOT / "configs/scenes" / f"{name}.yaml"))
    return data


def test_a_request_gives_the_same_plan_as_planning_locally():
    local = plan_scene(
        load_scene(ROOT / "configs/scenes/a.yaml"),
        PlanOptions("proposed", "fixed", SAFETY_S, 20, 0, max_expansions=BUDGET),
    )
    remote = json.loads(
        plan_request(json.dumps({"scene": _scene_data("a"), "options": {"times": "fixed"}}).encode(), "w")
    )
    remote["stats"].pop("worker")
    assert remote == json.loads(local.to_json()) | {"stats": remote["stats"]}
    assert remote["search"] == local.to_dict()["search"]


def test_a_bad_request_is_a_failed_plan_naming_the_problem():
    bad = json.loads(plan_request(b'{"scene": {"format": "tamp-scene/9"}}', "w"))
    assert bad["success"] is False and "format" in bad["reason"]
    assert json.loads(plan_request(b"not json", "w"))["success"] is False


@pytest.mark.slow
def test_bench_via_zenoh_spreads_trials_over_two_worker_processes(tmp_path):
    port = free_port()
    procs = []
    with zenoh.open(loopback(listen_port=port)) as session:
        try:
            for _ in range(2):
                procs.append(
                    subprocess.Popen(
                        [sys.executable, "-m", "tamp.cli", "plan-worker", "--connect", str(port)],
                        stderr=subprocess.DEVNULL,
                    )
                )
            deadline = time.time() + 30
            while time.time() < deadline and len(workers(session)) < 2:
                time.sleep(0.3)
            ids = workers(session)
            assert len(ids) == 2
            plan = remote_plan(
                session,
                _scene_data("a"),
                {"times": "fixed", "time_limit_s": SAFETY_S, "max_expansions": BUDGET},
                ids[0],
                120.0,
            )
            assert plan["success"] and plan["stats"]["worker"] == ids[0]
        finally:
            session.close()
            bench = None
            try:
                bench_port = port
                bench = subprocess.run(
                    [
                        sys.executable,
                        "-m",
                        "tamp.cli",
                        "bench",
                        str(ROOT / "configs/scenes/a.yaml"),
                        "--trials",
                        "4",
                        "--planners",
                        "proposed",
                        "--via",
                        "zenoh",
                        "--listen",
                        str(bench_port),
                        "--out",
                        str(tmp_path),
                        "--max-expansions",
                        str(BUDGET),
                        "--workers",
                        "2",
                    ],
                    capture_output=True,
                    text=True,
                    timeout=300,
                )
            finally:
                for p in procs:
                    p.terminate()
                    p.wait(10)
    assert bench is not None and bench.returncode == 0, bench.stderr
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and all(r["success"] for r in rows)
    assert len({r["worker"] for r in rows}) == 2


def _view_inputs(name: str, grasping: bool):
    """A perceived view of a scene, as the runtime plans from it: scene, poses, seen space."""
    from perception.tracker import WorldTracker
    from tamp.benchmark import trial_scene
    from tamp.geometry import Pose2
    from tamp.world import RobotPoses
    from tests.conftest import head_view

    truth = load_scene(ROOT / "configs/scenes" / f"{name}.yaml")
    if grasping:
        truth = trial_scene(truth, 0, 0, "grasp")  # the target in view from the start
    base = Pose2(0.0, 0.0, 0.0)
    frame, T, template = head_view(truth, base)
    tracker = WorldTracker(template, 0, 0.08)
    obs, scene, _, _ = tracker.perceive(frame.points, frame.rgb, T)
    assert (obs.target_pose is not None) == grasping
    current = tracker.pose_index(base)
    tracker.look(scene, base, frame.points, T)
    return scene, RobotPoses(tracker.poses.poses, current), tracker.seen, tracker.workspace


@pytest.mark.parametrize("name,grasping", [("c", False), ("a", True)], ids=["search", "grasp"])
def test_a_view_request_gives_the_plan_the_runtime_would_make_locally(name, grasping):
    from bridge.failure_memory import Ban, PushKey
    from bridge.planner_service import plan_from_reply, view_request
    from bridge.planning_call import RuntimeOptions, plan_view

    scene, poses, seen, workspace = _view_inputs(name, grasping)
    banned = frozenset({Ban(0, PushKey(0, 1, 20), ((0.7, 0.1),))})  # an action found infeasible before: it travels too
    options = RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET))
    _, local = plan_view(scene, poses, seen, grasping, banned, options, workspace)
    req = view_request(scene, poses, seen, grasping, banned, options, workspace)
    reply = json.loads(plan_request(json.dumps(req).encode(), "w1"))  # through JSON, as over the wire
    assert reply["stats"]["worker"] == "w1"
    remote = plan_from_reply(reply, scene, grasping)
    assert remote.to_json(timing=False) == local.to_json(timing=False)  # byte for byte
    assert (remote.grasp_steps if grasping else remote.steps) == (local.grasp_steps if grasping else local.steps)
    assert len(remote.grasp_steps if grasping else remote.steps) > 0


@pytest.mark.slow
def test_simulate_with_a_remote_planner_grasps_and_its_plans_replay_locally(tmp_path):
    from bridge.replan import replan

    log = tmp_path / "a.mcap"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "simulate",
            str(ROOT / "configs/scenes/a.yaml"),
            "--remote-planner",
            "--record",
            str(log),
            "--max-expansions",
            str(BUDGET),
            "--time-limit",
            str(SAFETY_S),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "grasped the target" in r.stdout and "planned by worker" in r.stdout
    assert replan(log, plan_index=0).matches and replan(log, plan_index=1).matches  # a worker's plan is the local plan
