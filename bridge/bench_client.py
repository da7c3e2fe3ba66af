"""`tamp bench --via zenoh`: the trials spread over every planner worker that answers."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from typing import Any

import zenoh

from bridge.config import loopback
from bridge.planner_service import remote_plan, workers
from tamp.benchmark import TrialSpec, trial_scene
from tamp.errors import TampError
from tamp.world import load_scene, scene_to_dict


def remote_row(session: zenoh.Session, worker: str, spec: TrialSpec) -> dict[str, Any]:
    """One trial planned by one worker; the same row as a local `run_trial`."""
    base = load_scene(spec.scene_path)
    row: dict[str, Any] = {
        "scene": base.name,
        "trial": spec.trial,
        "planner": spec.planner,
        "mode": spec.mode,
        "seed": spec.seed,
        "worker": worker,
    }
    try:
        scene = trial_scene(base, spec.trial, spec.seed, spec.mode)
    except TampError as exc:
        row.update(
            success=False,
            reason=f"placement: {exc}",
            planning_time_s=0.0,
            branching_factor=0.0,
            expected_time_s=None,
            grasp_time_s=None,
        )
        return row
    data = scene_to_dict(scene)
    data["robot"] = str(scene.robot.source)
    plan = remote_plan(
        session,
        data,
        {
            "planner": spec.planner,
            "times": "fixed",
            "time_limit_s": spec.time_limit_s,
            "max_actions": spec.max_actions,
            "seed": spec.seed,
            "max_expansions": spec.max_expansions,
        },
        worker,
        spec.time_limit_s + 60.0,
    )
    s = plan.get("stats", {})
    row.update(
        success=plan["success"],
        reason=plan.get("reason"),
        expected_time_s=plan.get("search", {}).get("expected_time_s"),
        actions=len(plan.get("search", {}).get("actions", [])),
        planning_time_s=s.get("planning_time_s", 0.0),
        nodes_expanded=s.get("nodes_expanded"),
        nodes_generated=s.get("nodes_generated"),
        branching_factor=s.get("branching_factor", 0.0),
        hidden_poses=s.get("hidden_poses"),
    )
    return row


def run_remote(
    specs: list[TrialSpec],
    listen_port: int | None,
    connect_port: int | None,
    on_row: Callable[[], None],
    wait_s: float = 10.0,
    min_workers: int = 1,
) -> list[dict[str, Any]]:
    """Every trial, one thread per worker pulling from a shared queue; rows in spec order. The first
    trial waits for `min_workers` workers (at most `wait_s`); workers found later join."""
    import time

    with zenoh.open(loopback(listen_port=listen_port, connect_port=connect_port)) as session:
        deadline = time.monotonic() + wait_s
        ids = workers(session)
        while len(ids) < min_workers and time.monotonic() < deadline:
            time.sleep(0.5)
            ids = workers(session)
        if len(ids) < min_workers:
            raise TampError(
                f"tamp bench --via zenoh: {len(ids)} of the {min_workers} planner workers asked for answered "
                f"(tamp/worker/*) within {wait_s:.0f} s"
            )
        todo: queue.Queue = queue.Queue()
        for k, spec in enumerate(specs):
            todo.put((k, spec))
        rows: dict[int, dict[str, Any]] = {}
        errors: list[Exception] = []

        def work(worker: str) -> None:
            while True:
                try:
                    k, spec = todo.get_nowait()
                except queue.Empty:
                    return
                try:
                    rows[k] = remote_row(session, worker, spec)
                except TampError as exc:
                    errors.append(exc)
                    return
                on_row()

        # A worker that answers later (its liveliness token not yet seen at the first look) joins
        # while trials are left: one thread per worker, started as each is found.
        threads: dict[str, threading.Thread] = {}
        while True:
            for w in ids:
                if w not in threads and not todo.empty():
                    threads[w] = threading.Thread(target=work, args=(w,))
                    threads[w].start()
            if todo.empty() or errors:
                break
            time.sleep(0.5)
            ids = workers(session)
        for t in threads.values():
            t.join()
        if errors and len(rows) < len(specs):
            raise errors[0]
        return [rows[k] for k in range(len(specs))]
