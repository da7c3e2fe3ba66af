"""Faults over real zenoh sessions and processes: the runtime lost, the driver lost."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time

import pytest
import zenoh

from bridge.config import free_port, loopback
from bridge.driver_client import sim_driver_argv
from bridge.runtime import Runtime, RuntimeOptions
from bridge.schema import Keys, dumps
from tamp.planner import PlanOptions
from tamp.world import load_scene
from tests.conftest import BUDGET, ROOT, SAFETY_S, stop_process

KEYS = Keys()
SCENE = ROOT / "configs/scenes/a.yaml"


def _driver(port: int, speed: float) -> subprocess.Popen:
    return subprocess.Popen(sim_driver_argv(SCENE, speed, port))


def _wait_driver(session, timeout_s: float = 30.0) -> None:
    deadline = time.time() + timeout_s
    while time.time() < deadline and not list(session.liveliness().get(KEYS.driver_token, timeout=1.0)):
        time.sleep(0.2)


def test_the_driver_stops_a_motion_when_the_runtime_vanishes():
    port = free_port()
    proc = _driver(port, speed=1.0)  # real time: a 2 m drive takes 8 s
    try:
        with zenoh.open(loopback(connect_port=port)) as session:
            _wait_driver(session)
            token = session.liveliness().declare_token(KEYS.runtime_token)
            time.sleep(0.5)
            replies = []
            asker = threading.Thread(
                target=lambda: replies.extend(
                    json.loads(r.ok.payload.to_bytes())
                    for r in session.get(
                        KEYS.base_goto, payload=dumps({"id": "long", "path": [[-2.0, 0.0, 0.0]]}), timeout=20.0
                    )
                )
            )
            start = time.monotonic()
            asker.start()
            time.sleep(1.0)
            token.undeclare()  # the runtime is gone
            asker.join(20.0)
            elapsed = time.monotonic() - start
        assert replies and replies[0]["ok"] is False and replies[0]["error"] == "stopped"
        assert elapsed < 5.0  # stopped, not driven to the end (8 s)
    finally:
        stop_process(proc)


@pytest.mark.slow
def test_a_lost_driver_ends_the_run_with_a_fault_after_the_bound():
    port = free_port()
    proc = _driver(port, speed=1.0)
    try:
        with zenoh.open(loopback(connect_port=port)) as session:
            _wait_driver(session)
            runtime = Runtime(
                session,
                KEYS,
                load_scene(SCENE),
                RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET), driver_wait_s=3.0),
            )
            result = {}
            t = threading.Thread(target=lambda: result.setdefault("report", runtime.run()))
            t.start()
            time.sleep(4.0)  # mid-run: observing, planning or driving
            proc.kill()
            start = time.monotonic()
            t.join(120.0)
            waited = time.monotonic() - start
        report = result["report"]
        assert not report.success
        assert "driver" in report.reason and ("lost" in report.reason or "no reply" in report.reason), report.reason
        assert waited < 60.0
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)


@pytest.mark.slow
def test_tamp_run_grasps_the_target_with_a_separate_driver_process(tmp_path):
    port = free_port()
    proc = _driver(port, speed=50.0)
    try:
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "tamp.cli",
                "run",
                str(SCENE),
                "--connect",
                str(port),
                "--record",
                str(tmp_path / "run.mcap"),
                "--max-expansions",
                str(BUDGET),
                "--time-limit",
                str(SAFETY_S),
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )
    finally:
        stop_process(proc)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "grasped the target" in r.stdout
    # The robot's clock is its odometry's: the account's times are the driver's, not zero.
    from bridge.recording import read_log

    log = read_log(tmp_path / "run.mcap")
    events = [log.decode(m) for m in log.topic("/tamp/events")]
    assert events[-1]["time_s"] > 1.0 and "grasped" in events[-1]["text"]


@pytest.mark.slow
def test_a_driver_killed_mid_drive_and_restarted_is_resumed_to_a_grasp(tmp_path):
    """The driver keeps its world in a state file (a real robot stays where it stands); killed
    during the first drive and started again, the runtime waits, checks the arm is home, looks
    afresh, relocalises and goes on to hold the target."""
    state = tmp_path / "world.json"
    port = free_port()

    def start(speed: float) -> subprocess.Popen:
        return subprocess.Popen(sim_driver_argv(SCENE, speed, port, "--state", str(state)), stderr=subprocess.DEVNULL)

    proc = start(0.5)  # slow at first: a drive takes seconds, time to kill it during one
    try:
        with zenoh.open(loopback(connect_port=port)) as session:
            _wait_driver(session)
            phases = []
            sub = session.declare_subscriber(KEYS.status, lambda s: phases.append(json.loads(s.payload.to_bytes())))
            runtime = Runtime(
                session,
                KEYS,
                load_scene(SCENE),
                RuntimeOptions(PlanOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET), driver_wait_s=30.0),
            )
            result = {}
            t = threading.Thread(target=lambda: result.setdefault("report", runtime.run()))
            t.start()
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and not any(
                p["phase"] == "act" and (p["action"] or "").startswith("move") for p in phases
            ):
                time.sleep(0.05)
            time.sleep(0.5)  # inside the drive
            proc.kill()
            proc.wait(10)
            time.sleep(1.0)
            proc = start(50.0)
            t.join(300.0)
            sub.undeclare()
        report = result["report"]
        text = "\n".join(report.events)
        assert "driver lost" in text and "driver back: resuming" in text, text
        assert report.success, text
        assert state.is_file()
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
