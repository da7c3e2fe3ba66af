"""Planning as a service: worker processes answer `tamp/plan`; `tamp bench --via zenoh` uses them all."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import zenoh

from bridge.config import free_port, loopback
from bridge.planner_service import plan_request, remote_plan, workers
from tamp.planner import PlanOptions, plan_scene
from tamp.world import load_scene, scene_to_dict
from tests.conftest import ROOT


def _scene_data(name: str) -> dict:
    data = scene_to_dict(load_scene(ROOT / "configs/scenes" / f"{name}.yaml"))
    return data


def test_a_request_gives_the_same_plan_as_planning_locally():
    local = plan_scene(load_scene(ROOT / "configs/scenes/a.yaml"), PlanOptions("proposed", "fixed", 60.0, 20, 0))
    remote = json.loads(plan_request(json.dumps({"scene": _scene_data("a"), "options": {"times": "fixed"}}).encode(), "w"))
    remote["stats"].pop("worker")
    assert remote == json.loads(local.to_json()) | {"stats": remote["stats"]}
    assert remote["search"] == local.to_dict()["search"]


def test_a_bad_request_is_a_failed_plan_naming_the_problem():
    bad = json.loads(plan_request(b'{"scene": {"format": "tamp-scene/9"}}', "w"))
    assert bad["success"] is False and "format" in bad["reason"]
    assert json.loads(plan_request(b"not json", "w"))["success"] is False


def test_bench_via_zenoh_spreads_trials_over_two_worker_processes(tmp_path):
    port = free_port()
    procs = []
    with zenoh.open(loopback(listen_port=port)) as session:
        try:
            for _ in range(2):
                procs.append(subprocess.Popen([sys.executable, "-m", "tamp.cli", "plan-worker", "--connect", str(port)], stderr=subprocess.DEVNULL))
            deadline = time.time() + 30
            while time.time() < deadline and len(workers(session)) < 2:
                time.sleep(0.3)
            ids = workers(session)
            assert len(ids) == 2
            plan = remote_plan(session, _scene_data("a"), {"times": "fixed"}, ids[0], 60.0)
            assert plan["success"] and plan["stats"]["worker"] == ids[0]
        finally:
            session.close()
            bench = None
            try:
                bench_port = port
                bench = subprocess.run([sys.executable, "-m", "tamp.cli", "bench", str(ROOT / "configs/scenes/a.yaml"), "--trials", "4", "--planners", "proposed",
                                        "--via", "zenoh", "--listen", str(bench_port), "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
            finally:
                for p in procs:
                    p.terminate()
                    p.wait(10)
    assert bench is not None and bench.returncode == 0, bench.stderr
    rows = [json.loads(line) for line in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 4 and all(r["success"] for r in rows)
    assert len({r["worker"] for r in rows}) == 2
