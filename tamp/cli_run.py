"""The `tamp` commands that drive a robot: the simulated driver (`sim-driver`), a whole run on it
(`simulate`), and a run against a real driver (`run`)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from tamp.cli_io import (
    EXIT_NO_PLAN,
    EXIT_RUNTIME,
    check_limits,
    check_physics,
    check_speed,
    err,
    fail,
    load_sim_scene,
    out,
)
from tamp.errors import SceneError, TampError


def sim_driver(
    scene_path: Path = typer.Argument(..., metavar="SCENE.yaml", help="the true world, the target's pose included"),
    listen: int = typer.Option(7447, "--listen", help="TCP port on 127.0.0.1 to listen on"),
    physics: str = typer.Option(
        "kinematic",
        "--physics",
        help="kinematic (fast, 2.5D) or mujoco (MuJoCo contacts: the judge of grasps and pushes)",
    ),
    speed: float = typer.Option(20.0, "--speed", help="simulated seconds per wall-clock second"),
    seed: int = typer.Option(0, "--seed", help="seed of the execution and sensor noise"),
    robot_name: str = typer.Option("ario", "--robot", help="the <robot> of the key space"),
    zenoh_config: Path | None = typer.Option(
        None,
        "--zenoh-config",
        help="a zenoh json5 config (e.g. configs/zenoh/secure.json5) instead of the loopback peer; --listen is ignored",
    ),
    state: Path | None = typer.Option(
        None,
        "--state",
        help="keep the world here after every command, and start from it when it exists (a restarted driver goes on "
        "where the robot stands)",
    ),
) -> None:
    """A simulated ARIO driver as a zenoh node, until interrupted."""
    check_speed(speed)
    check_physics(physics)
    import logging
    import signal
    import threading

    from bridge.config import loopback
    from bridge.sim_driver import run_sim_driver

    logging.basicConfig(level=logging.WARNING, format="sim-driver: %(levelname)s %(message)s")
    try:
        scene = load_sim_scene(scene_path)
    except TampError as exc:
        fail(exc)
        return
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if zenoh_config is not None:
        from bridge.config import from_file

        try:
            config = from_file(zenoh_config)
        except TampError as exc:
            fail(exc)
            return
    else:
        config = loopback(listen_port=listen)
    try:
        run_sim_driver(scene, config, robot_name, speed, seed, stop, state, physics)
    except TampError as exc:
        fail(exc)


def simulate(
    scene_path: Path = typer.Argument(..., metavar="SCENE.yaml", help="the true world, the target's pose included"),
    physics: str = typer.Option(
        "kinematic",
        "--physics",
        help="the simulated driver's world: kinematic (fast, 2.5D) or mujoco (MuJoCo contacts)",
    ),
    speed: float = typer.Option(50.0, "--speed", help="simulated seconds per wall-clock second"),
    seed: int = typer.Option(0, "--seed", help="seed of noise and planning"),
    planner: str = typer.Option("proposed", "--planner", help="proposed | greedy | astar"),
    times: str = typer.Option("fixed", "--times", help="search action times while running: fixed or motion"),
    record: Path | None = typer.Option(
        None, "--record", help="the run's MCAP file (default runs/<scene>-<UTC time>.mcap)"
    ),
    no_record: bool = typer.Option(False, "--no-record", help="record nothing"),
    rrd: Path | None = typer.Option(
        None, "--rrd", help="also write a rerun recording of the run (clouds, robot, world model, plans over time)"
    ),
    remote_planner: bool = typer.Option(
        False, "--remote-planner", help="plan in a `tamp plan-worker` process over zenoh instead of in the runtime"
    ),
    time_limit: float = typer.Option(60.0, "--time-limit", help="wall-clock limit of each planning call, s"),
    max_expansions: int | None = typer.Option(
        None, "--max-expansions", help="node budget of each search of a planning call"
    ),
) -> None:
    """Closed loop on the simulated robot: the driver and the runtime as two processes on loopback zenoh."""
    import subprocess
    import time

    import zenoh

    from bridge.config import free_port, loopback
    from bridge.driver_client import sim_clock, sim_driver_argv, wait_for_child_driver
    from bridge.runtime import Runtime, RuntimeOptions
    from bridge.schema import Keys

    check_speed(speed)
    check_physics(physics)
    check_limits(time_limit, None, max_expansions)
    try:
        scene = load_sim_scene(scene_path)
    except TampError as exc:
        fail(exc)
        return
    port = free_port()
    driver = subprocess.Popen(sim_driver_argv(scene_path, speed, port, "--seed", str(seed), "--physics", physics))
    # zenoh peers do not route for each other: the worker connects to the runtime's own port.
    runtime_port = free_port() if remote_planner else None
    worker = (
        subprocess.Popen([sys.executable, "-m", "tamp.cli", "plan-worker", "--connect", str(runtime_port)])
        if remote_planner
        else None
    )
    keys = Keys("ario")
    start = time.perf_counter()
    if no_record and rrd is not None and record is None:
        import tempfile

        record = Path(tempfile.mkdtemp(prefix="tamp-run-")) / "run.mcap"  # the rerun file is made from it
    recording = _open_recording(record, no_record and rrd is None, scene.name)
    try:
        with zenoh.open(loopback(connect_port=port, listen_port=runtime_port)) as session:
            try:
                wait_for_child_driver(session, keys, driver)
            except TampError as exc:
                fail(exc)
            if worker is not None:
                _wait_for_worker(session)
            # the runtime's defaults (the weighted fallback search among them) with the command's choices
            options = RuntimeOptions().replace(
                planner=planner,
                times=times,
                time_limit_s=time_limit,
                seed=seed,
                max_expansions=max_expansions,
                planner_via="zenoh" if remote_planner else "local",
            )
            runtime = Runtime(
                session,
                keys,
                scene,
                options,
                clock=sim_clock(session, keys),
                on_event=lambda line: out.print(line, highlight=False),
                recording=recording,
            )
            report = runtime.run()
    finally:
        for proc in (driver, worker):
            if proc is not None:
                _stop_child(proc)
        if recording is not None:
            recording.close()
    _finish(report, scene.name, time.perf_counter() - start, recording)
    if rrd is not None and recording is not None:
        from bridge.recording import read_log
        from bridge.viz import write_run_rrd

        write_run_rrd(rrd, read_log(recording.path))
        out.print(f"rerun recording: {rrd}", highlight=False)


def _stop_child(proc, grace_s: float = 10.0) -> None:
    """Stop a child process: asked (SIGTERM) first, killed if it has not ended within `grace_s`,
    so no driver or worker outlives the command (and holds its output pipes open)."""
    import subprocess

    proc.terminate()
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        err.print(
            f"[yellow]warning:[/] pid {proc.pid} did not stop within {grace_s:g} s of SIGTERM; killed", highlight=False
        )
        proc.kill()
        proc.wait()


def _wait_for_worker(session, timeout_s: float = 30.0) -> None:
    import time

    from bridge.planner_service import workers

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not workers(session, 1.0):
        time.sleep(0.2)


def _open_recording(path: Path | None, off: bool, scene_name: str):
    """The run's MCAP recording (None with --no-record)."""
    if off:
        return None
    from datetime import UTC, datetime

    from bridge.recording import RunRecording

    if path is None:
        path = Path("runs") / f"{scene_name}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}.mcap"
    return RunRecording(path)


def run(
    scene_path: Path = typer.Argument(
        ...,
        metavar="SCENE.yaml",
        help="the robot, the shelf cell's rough prior and the target's shape (objects and target pose are ignored)",
    ),
    connect: int = typer.Option(7447, "--connect", help="TCP port on 127.0.0.1 of the driver's zenoh node"),
    zenoh_config: Path | None = typer.Option(
        None, "--zenoh-config", help="a zenoh json5 config instead of the loopback peer"
    ),
    robot_name: str = typer.Option("ario", "--robot", help="the <robot> of the key space"),
    seed: int = typer.Option(0, "--seed", help="seed of planning"),
    planner: str = typer.Option("proposed", "--planner", help="proposed | greedy | astar"),
    record: Path | None = typer.Option(
        None, "--record", help="the run's MCAP file (default runs/<scene>-<UTC time>.mcap)"
    ),
    no_record: bool = typer.Option(False, "--no-record", help="record nothing"),
    planner_via: str = typer.Option(
        "local", "--planner-via", help="local (in this process) or zenoh (any tamp plan-worker on tamp/plan)"
    ),
    time_limit: float = typer.Option(60.0, "--time-limit", help="wall-clock limit of each planning call, s"),
    max_expansions: int | None = typer.Option(
        None, "--max-expansions", help="node budget of each search of a planning call"
    ),
) -> None:
    """The runtime as a zenoh node: find and grasp the target with whatever driver answers on the key space."""
    import zenoh

    from bridge.config import from_file, loopback
    from bridge.runtime import Runtime, RuntimeOptions
    from bridge.schema import Keys
    from tamp.world import load_scene

    if planner_via not in ("local", "zenoh"):
        fail(SceneError("--planner-via", "value", "must be local or zenoh"))
    check_limits(time_limit, None, max_expansions)
    try:
        scene = load_scene(scene_path)
        config = from_file(zenoh_config) if zenoh_config is not None else loopback(connect_port=connect)
    except TampError as exc:
        fail(exc)
        return
    recording = _open_recording(record, no_record, scene.name)
    try:
        with zenoh.open(config) as session:
            report = Runtime(
                session,
                Keys(robot_name),
                scene,
                RuntimeOptions().replace(
                    planner=planner,
                    time_limit_s=time_limit,
                    seed=seed,
                    max_expansions=max_expansions,
                    planner_via=planner_via,
                ),
                on_event=lambda line: out.print(line, highlight=False),
                recording=recording,
            ).run()
    finally:
        if recording is not None:
            recording.close()
    _finish(report, scene.name, None, recording)


def _finish(report, scene_name: str, wall_s: float | None, recording=None) -> None:
    """The account of a run; exit 1 when no plan was found, 3 on a runtime fault."""
    r = report
    if recording is not None:
        out.print(
            f"recorded {recording.messages} messages to {recording.path} (tamp replan {recording.path} plans from it "
            "again)",
            highlight=False,
        )
    out.print(
        f"[bold]{'grasped the target' if r.success else 'failed'}[/] on scene {scene_name}: "
        + (
            f"found after {r.found_s:.1f} s (the first plan expected {r.expected_found_s or 0:.1f} s), "
            if r.found_s is not None
            else ""
        )
        + (f"held after {r.grasped_s:.1f} s of robot time; " if r.grasped_s is not None else "")
        + f"{r.replans} re-plans, {r.deviations} deviations from the prediction"
        + (f"; {wall_s:.1f} s wall clock" if wall_s is not None else ""),
        highlight=False,
    )
    if not r.success:
        err.print(f"[bold red]error:[/] {r.reason}", highlight=False)
        raise typer.Exit(EXIT_NO_PLAN if r.reason and r.reason.startswith("no plan") else EXIT_RUNTIME)
