"""The `tamp` command (spec/cli.md). The only module in tamp/ that prints, exits or wires packages."""

from __future__ import annotations

import sys
from datetime import UTC
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from tamp.errors import LogError, SceneError, TampError

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Find and grasp a hidden object in a shelf (ario-tamp)."
)
out = Console(soft_wrap=True)
err = Console(stderr=True)

EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_RUNTIME = 1, 2, 3


@app.callback()
def _root() -> None:
    """Find and grasp a hidden object in a shelf (ario-tamp)."""


def _check_limits(
    time_limit_s: float | None, max_actions: int | None = None, max_expansions: int | None = None
) -> None:
    """Planning limits must be positive (and finite, for the time): one clear line, exit 2."""
    import math

    if time_limit_s is not None and not (math.isfinite(time_limit_s) and time_limit_s > 0):
        _fail(SceneError("--time-limit", "value", f"must be a positive number of seconds, got {time_limit_s:g}"))
    for name, value in (("--max-actions", max_actions), ("--max-expansions", max_expansions)):
        if value is not None and value < 1:
            _fail(SceneError(name, "value", f"must be at least 1, got {value}"))


def _check_physics(physics: str) -> None:
    if physics not in ("kinematic", "mujoco"):
        _fail(SceneError("--physics", "value", f"must be kinematic or mujoco, got {physics!r}"))


def _check_speed(speed: float) -> None:
    """A simulation speed must be a positive, finite factor: one clear line, exit 2."""
    import math

    if not (math.isfinite(speed) and speed > 0):
        _fail(
            SceneError("--speed", "value", f"must be a positive number of simulated seconds per second, got {speed:g}")
        )


def _fail(exc: TampError) -> None:
    err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT if isinstance(exc, (SceneError, LogError)) else EXIT_RUNTIME)


@app.command()
def inspect(
    scene_path: Path = typer.Argument(..., metavar="SCENE.yaml", help="a tamp-scene/1 file"),
    png: Path | None = typer.Option(None, "--png", help="draw a top view to this PNG file"),
) -> None:
    """Print the scene, the number of possible hidden target poses N_HT, and what each candidate pose reveals."""
    from tamp.problem import build_problem
    from tamp.world import load_scene

    try:
        scene = load_scene(scene_path)
        problem = build_problem(scene)
    except TampError as exc:
        _fail(exc)
        return
    ws = scene.workspace
    out.print(f"[bold]scene {scene.name}[/]: {scene.description}", highlight=False)
    nx, ny, nz = ws.shape
    out.print(
        f"workspace {ws.min_m} .. {ws.max_m} m, voxel {ws.voxel_m * 100:g} cm, grid {nx}x{ny}x{nz}; robot "
        f"{scene.robot.name}",
        highlight=False,
    )
    objects = Table(title="objects", title_justify="left")
    for col in ("id", "shape", "x m", "y m", "yaw deg", "class"):
        objects.add_column(col)
    spread = scene.robot.gripper.spread_max_m
    for o in scene.objects:
        kind = "large" if 2 * o.shape.bounding_radius_m > spread else "small"
        objects.add_row(o.id, _describe(o.shape), f"{o.pose.x_m:.3f}", f"{o.pose.y_m:.3f}", f"{o.pose.yaw_deg:g}", kind)
    out.print(objects)
    out.print(
        f"target: {_describe(scene.target.shape)}"
        + ("" if scene.target.pose is None else f", true pose {scene.target.pose.as_list()}"),
        highlight=False,
    )
    out.print(f"N_HT = {problem.hidden.n} possible hidden target poses (from the start pose)")
    poses = Table(title="robot pose candidates", title_justify="left")
    for col in ("pose", "x m", "y m", "yaw deg", "reveals"):
        poses.add_column(col)
    objs = problem.objects()
    for i, p in enumerate(problem.robot_poses.poses):
        view = problem.visibility.view(i, objs)
        frac = problem.hidden.revealed(view.visible).mean() if problem.hidden.n else 0.0
        label = f"{i}" + (" (start)" if i == problem.robot_poses.start else "")
        poses.add_row(label, f"{p.x_m:.3f}", f"{p.y_m:.3f}", f"{p.yaw_deg:.1f}", f"{frac:.1%}")
    out.print(poses)
    if png is not None:
        from tamp.drawing import draw_top_view

        draw_top_view(problem, png)
        out.print(f"top view written to {png}", highlight=False)


@app.command()
def plan(
    scene_path: Path = typer.Argument(
        ..., metavar="SCENE.yaml", help="a tamp-scene/1 file, - for stdin (e.g. from tamp perceive)"
    ),
    planner: str = typer.Option("proposed", "--planner", help="proposed | greedy | astar"),
    times: str = typer.Option(
        "motion", "--times", help="motion (OMPL + coal motion plans) or fixed (the thesis's 45 / 80 / 60 s)"
    ),
    time_limit: float = typer.Option(600.0, "--time-limit", help="planning time limit, s"),
    max_actions: int = typer.Option(20, "--max-actions", help="most actions in a plan"),
    max_expansions: int | None = typer.Option(
        None,
        "--max-expansions",
        help="node budget of each search: with it, the plan depends only on the inputs and the seed",
    ),
    seed: int = typer.Option(0, "--seed", help="seed of every random choice"),
    json_path: str | None = typer.Option(None, "--json", help="write the plan JSON here (- for stdout)"),
    no_timing: bool = typer.Option(
        False, "--no-timing", help="leave wall-clock planning time out of the JSON (byte-stable output)"
    ),
    reach: str = typer.Option(
        "corridor",
        "--reach",
        help="accessibility: corridor (geometric, fast) or coal (IK + coal collision of the approach)",
    ),
    rrd: Path | None = typer.Option(
        None, "--rrd", help="write a rerun recording of the scene, the plan and the search tree here"
    ),
) -> None:
    """Plan the search for the hidden target (and the grasp after it, where the scene gives its true pose)."""
    from tamp.planner import PLANNERS, PlanOptions, plan_scene
    from tamp.problem import build_problem

    if planner not in PLANNERS:
        _fail(SceneError("--planner", "value", f"must be one of {', '.join(PLANNERS)}"))
    if times not in ("motion", "fixed"):
        _fail(SceneError("--times", "value", "must be motion or fixed"))
    if reach not in ("corridor", "coal"):
        _fail(SceneError("--reach", "value", "must be corridor or coal"))
    _check_limits(time_limit, max_actions, max_expansions)
    try:
        scene = _load_scene_arg(scene_path)
        problem = build_problem(scene)
        timer = None
        if times == "motion":
            from motion.timing import MotionTimes

            timer = MotionTimes.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace, seed)
        checker = None
        if reach == "coal":
            from motion.reach import CoalReach

            checker = CoalReach.from_spec(scene.robot, problem.robot_poses.poses, scene.workspace)
    except TampError as exc:
        _fail(exc)
        return
    progress = _Progress(err) if sys.stderr.isatty() else None
    tree = None
    if rrd is not None:
        from bridge.viz import TreeRecorder

        tree = TreeRecorder()
    observers = [o for o in (progress, tree) if o is not None]
    on_expand = (lambda event: [o(event) for o in observers]) if observers else None
    result = plan_scene(
        scene,
        PlanOptions(planner, times, time_limit, max_actions, seed, max_expansions=max_expansions),
        on_expand=on_expand,
        timer=timer,
        reach=checker,
        problem=problem,
    )
    if tree is not None:
        from bridge.viz import write_plan_rrd

        write_plan_rrd(rrd, problem, result, tree)
    if progress is not None:
        progress.close()
    _emit_plan(result, json_path, no_timing)
    if not result.success:
        raise typer.Exit(EXIT_NO_PLAN)


@app.command()
def bench(
    scenes: list[Path] = typer.Argument(
        None, metavar="[SCENE.yaml ...]", help="scenes to evaluate (default: configs/scenes/*.yaml)"
    ),
    trials: int = typer.Option(10, "--trials", help="seeded re-placements per scene"),
    planners: str = typer.Option(
        "proposed,greedy,astar", "--planners", help="comma-separated: proposed, greedy, astar"
    ),
    time_limit: float = typer.Option(
        60.0, "--time-limit", help="planning time limit per trial, s (the thesis used 600)"
    ),
    max_actions: int = typer.Option(20, "--max-actions", help="a plan with more actions fails (thesis 5.2)"),
    max_expansions: int | None = typer.Option(
        None, "--max-expansions", help="node budget per trial and search: results independent of the machine's load"
    ),
    jobs: int = typer.Option(1, "--jobs", help="trials in parallel processes"),
    seed: int = typer.Option(0, "--seed", help="seed of the re-placements"),
    mode: str = typer.Option("search", "--mode", help="search (5.2) or grasp (5.3: the target visible from the start)"),
    out_dir: Path = typer.Option(
        Path("bench-out"), "--out", help="directory for results.jsonl, table.md and the plots"
    ),
    via: str = typer.Option(
        "local", "--via", help="local (this machine's processes) or zenoh (whatever `tamp plan-worker`s answer)"
    ),
    connect: int | None = typer.Option(
        None, "--connect", help="with --via zenoh: TCP port on 127.0.0.1 of a zenoh node that reaches the workers"
    ),
    listen: int | None = typer.Option(
        None, "--listen", help="with --via zenoh: listen on this port for workers started with --connect"
    ),
) -> None:
    """Run the thesis's evaluation: Table 5-2 and Figures 5.3-5.5 (or 5.7-5.9 with --mode grasp)."""
    from concurrent.futures import ProcessPoolExecutor

    from rich.progress import Progress

    from tamp.benchmark import TrialSpec, plot, run_trial, summarise, write_rows
    from tamp.world import CONFIG_DIR, load_scene

    names = [p.strip() for p in planners.split(",") if p.strip()]
    bad = [p for p in names if p not in ("proposed", "greedy", "astar")]
    if bad or not names:
        _fail(
            SceneError(
                "--planners", "value", f"unknown planner {bad[0] if bad else '(none)'}; use proposed, greedy, astar"
            )
        )
    if mode not in ("search", "grasp"):
        _fail(SceneError("--mode", "value", "must be search or grasp"))
    _check_limits(time_limit, max_actions, max_expansions)
    for name, value in (("--trials", trials), ("--jobs", jobs)):
        if value < 1:
            _fail(SceneError(name, "value", f"must be at least 1, got {value}"))
    if mode == "grasp":
        names = [p for p in names if p != "greedy"] or ["proposed"]
    paths = scenes or sorted((CONFIG_DIR / "scenes").glob("*.yaml"))
    try:
        for p in paths:
            load_scene(p)
    except TampError as exc:
        _fail(exc)
    if via not in ("local", "zenoh"):
        _fail(SceneError("--via", "value", "must be local or zenoh"))
    if via == "zenoh" and mode != "search":
        _fail(SceneError("--via", "value", "zenoh workers run --mode search only"))
    specs = [
        TrialSpec(str(p), t, planner, seed, time_limit, max_actions, mode, max_expansions)
        for p in paths
        for t in range(trials)
        for planner in names
    ]
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    with Progress(console=err, disable=not sys.stderr.isatty()) as progress:
        task = progress.add_task("trials", total=len(specs))
        if via == "zenoh":
            from bridge.bench_client import run_remote

            try:
                rows = run_remote(specs, listen, connect, lambda: progress.advance(task))
            except TampError as exc:
                _fail(exc)
        elif jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for row in pool.map(run_trial, specs):
                    rows.append(row)
                    progress.advance(task)
        else:
            for spec in specs:
                rows.append(run_trial(spec))
                progress.advance(task)
    write_rows(rows, out_dir / "results.jsonl")
    table = summarise(rows, names)
    (out_dir / "table.md").write_text(table)
    figures = plot(rows, names, out_dir)
    out.print(table, highlight=False, soft_wrap=True)
    out.print(
        f"wrote {out_dir / 'results.jsonl'}, {out_dir / 'table.md'}, " + ", ".join(str(f) for f in figures),
        highlight=False,
    )


class _Progress:
    """A live line on a terminal for searches that run over a second."""

    def __init__(self, console: Console) -> None:
        import time

        self._console = console
        self._t0 = time.perf_counter()
        self._last = 0.0
        self._shown = False

    def __call__(self, event) -> None:
        if event.planning_time_s < 1.0 or event.planning_time_s - self._last < 0.2:
            return
        self._last = event.planning_time_s
        self._shown = True
        self._console.file.write(
            f"\r  searching: {event.expanded} expanded, {event.generated} generated, best f {event.g + event.h:.1f} "
            f"s, {event.planning_time_s:.1f} s "
        )
        self._console.file.flush()

    def close(self) -> None:
        if self._shown:
            self._console.file.write("\n")


@app.command("plan-worker")
def plan_worker(
    connect: int | None = typer.Option(None, "--connect", help="TCP port on 127.0.0.1 to connect to"),
    listen: int | None = typer.Option(None, "--listen", help="TCP port on 127.0.0.1 to listen on"),
) -> None:
    """Serve plan requests on `tamp/plan` (and `tamp/plan/<id>`) until interrupted."""
    import logging
    import signal
    import threading

    import zenoh

    from bridge.config import loopback
    from bridge.planner_service import PlannerWorker

    logging.basicConfig(level=logging.WARNING, format="plan-worker: %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with zenoh.open(loopback(listen_port=listen, connect_port=connect)) as session:
        worker = PlannerWorker(session)
        err.print(f"plan-worker {worker.id} serving tamp/plan", highlight=False)
        stop.wait()
        worker.close()


@app.command("sim-driver")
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
    _check_speed(speed)
    _check_physics(physics)
    import logging
    import signal
    import threading

    from bridge.config import loopback
    from bridge.sim_driver import run_sim_driver

    logging.basicConfig(level=logging.WARNING, format="sim-driver: %(levelname)s %(message)s")
    try:
        scene = _load_sim_scene(scene_path)
    except TampError as exc:
        _fail(exc)
        return
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if zenoh_config is not None:
        from bridge.config import from_file

        try:
            config = from_file(zenoh_config)
        except TampError as exc:
            _fail(exc)
            return
    else:
        config = loopback(listen_port=listen)
    try:
        run_sim_driver(scene, config, robot_name, speed, seed, stop, state, physics)
    except TampError as exc:
        _fail(exc)


@app.command()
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
    from bridge.runtime import Runtime, RuntimeOptions, sim_clock
    from bridge.schema import Keys

    _check_speed(speed)
    _check_physics(physics)
    _check_limits(time_limit, None, max_expansions)
    try:
        scene = _load_sim_scene(scene_path)
    except TampError as exc:
        _fail(exc)
        return
    port = free_port()
    driver = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tamp.cli",
            "sim-driver",
            str(scene_path),
            "--listen",
            str(port),
            "--speed",
            str(speed),
            "--seed",
            str(seed),
            "--physics",
            physics,
        ]
    )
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
            if worker is not None:
                _wait_for_worker(session)
            options = RuntimeOptions(
                planner=planner,
                times=times,
                seed=seed,
                planner_via="zenoh" if remote_planner else "local",
                time_limit_s=time_limit,
                max_expansions=max_expansions,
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
    from datetime import datetime

    from bridge.recording import RunRecording

    if path is None:
        path = Path("runs") / f"{scene_name}-{datetime.now(UTC).strftime('%Y%m%dT%H%M%SZ')}.mcap"
    return RunRecording(path)


@app.command()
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
        _fail(SceneError("--planner-via", "value", "must be local or zenoh"))
    _check_limits(time_limit, None, max_expansions)
    try:
        scene = load_scene(scene_path)
        config = from_file(zenoh_config) if zenoh_config is not None else loopback(connect_port=connect)
    except TampError as exc:
        _fail(exc)
        return
    recording = _open_recording(record, no_record, scene.name)
    try:
        with zenoh.open(config) as session:
            report = Runtime(
                session,
                Keys(robot_name),
                scene,
                RuntimeOptions(
                    planner=planner,
                    seed=seed,
                    planner_via=planner_via,
                    time_limit_s=time_limit,
                    max_expansions=max_expansions,
                ),
                on_event=lambda line: out.print(line, highlight=False),
                recording=recording,
            ).run()
    finally:
        if recording is not None:
            recording.close()
    _finish(report, scene.name, None, recording)


@app.command()
def replan(
    log_path: Path = typer.Argument(
        ..., metavar="LOG.mcap", help="a recording of tamp run / simulate, or a ROS 2 bag in MCAP"
    ),
    at: float | None = typer.Option(
        None,
        "--at",
        help="log time, s: plan from the views up to it (default: a recording's first plan, a bag's last cloud)",
    ),
    plan_index: int | None = typer.Option(
        None, "--plan", help="on a recording: the runtime's planning call number N (0 = the first) instead of --at"
    ),
    scene_path: Path | None = typer.Option(
        None,
        "--scene",
        help="scene template (robot, shelf prior, target shape): required for a bag, replaces a recording's",
    ),
    planner: str | None = typer.Option(None, "--planner", help="proposed | greedy | astar (default: as recorded)"),
    times: str | None = typer.Option(None, "--times", help="fixed | motion (default: as recorded)"),
    time_limit: float | None = typer.Option(None, "--time-limit", help="planning time limit, s (default: as recorded)"),
    max_expansions: int | None = typer.Option(
        None, "--max-expansions", help="node budget of each search (default: as recorded)"
    ),
    seed: int | None = typer.Option(None, "--seed", help="seed (default: as recorded)"),
    reach: str | None = typer.Option(
        None,
        "--reach",
        help="accessibility: corridor (coal when it leaves nothing to do) or coal (default: as recorded)",
    ),
    json_path: str | None = typer.Option(None, "--json", help="write the plan JSON here (- for stdout)"),
    no_timing: bool = typer.Option(
        False, "--no-timing", help="leave wall-clock planning time out of the JSON (byte-stable output)"
    ),
    rrd: Path | None = typer.Option(
        None, "--rrd", help="write a rerun recording of the rebuilt scene, the plan and the search tree here"
    ),
    cloud_topic: str = typer.Option("/head/points", "--cloud-topic", help="sensor_msgs/msg/PointCloud2 topic"),
    odom_topic: str = typer.Option("/odom", "--odom-topic", help="nav_msgs/msg/Odometry topic"),
    tf_topic: str = typer.Option(
        "/tf", "--tf-topic", help="tf2_msgs/msg/TFMessage topic (its static twin is <topic>_static)"
    ),
    world_frame: str = typer.Option("world", "--world-frame", help="the fixed frame of /tf (map, odom, ...)"),
    base_frame: str = typer.Option("base_link", "--base-frame", help="the robot's base frame"),
) -> None:
    """Plan offline from a recorded run or a ROS 2 bag: rebuild the world model from the clouds and base
    poses, then plan."""
    from bridge.recording import Topics
    from bridge.replan import replan as replan_log
    from tamp.planner import PLANNERS
    from tamp.world import load_scene

    if planner is not None and planner not in PLANNERS:
        _fail(SceneError("--planner", "value", f"must be one of {', '.join(PLANNERS)}"))
    if times is not None and times not in ("motion", "fixed"):
        _fail(SceneError("--times", "value", "must be motion or fixed"))
    if reach is not None and reach not in ("corridor", "coal"):
        _fail(SceneError("--reach", "value", "must be corridor or coal"))
    _check_limits(time_limit, None, max_expansions)
    topics = Topics(
        cloud=cloud_topic,
        odom=odom_topic,
        tf=tf_topic,
        tf_static=f"{tf_topic}_static",
        world_frame=world_frame,
        base_frame=base_frame,
    )
    tree = None
    if rrd is not None:
        from bridge.viz import TreeRecorder

        tree = TreeRecorder()
    try:
        template = load_scene(scene_path) if scene_path is not None else None
        result = replan_log(
            log_path,
            at,
            template,
            {
                "planner": planner,
                "times": times,
                "time_limit_s": time_limit,
                "max_expansions": max_expansions,
                "seed": seed,
                "reach": reach,
            },
            topics,
            on_expand=tree,
            plan_index=plan_index,
        )
    except TampError as exc:
        _fail(exc)
        return
    for note in result.notes:
        err.print(f"[yellow]note:[/] {note}", highlight=False)
    plan = result.plan
    if tree is not None:
        from bridge.viz import write_plan_rrd

        write_plan_rrd(rrd, result.problem, plan, tree)
    _emit_plan(plan, json_path, no_timing)
    err.print(
        f"planned from {result.views} view(s) up to {result.at_s:.3f} s of the log"
        + (
            ""
            if result.matches is None
            else "; the same plan as the runtime made, byte for byte"
            if result.matches
            else "; it differs from the plan the runtime made then (options changed, or the time limit cut a "
            "search short)"
        ),
        highlight=False,
    )
    if not plan.success and not (plan.grasp and plan.grasp.get("success")):
        raise typer.Exit(EXIT_NO_PLAN)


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


def _load_sim_scene(scene_path: Path):
    """A scene the simulator can hold as its true world: the target's pose is required."""
    from tamp.world import load_scene

    scene = load_scene(scene_path)
    if scene.target.pose is None:
        raise SceneError(scene_path, "target.pose", "the simulator needs the target's true pose")
    return scene


def _load_scene_arg(scene_path: Path):
    """A scene from a file, or from stdin for `-`."""
    from tamp.world import load_scene, parse_yaml, scene_from_dict

    if str(scene_path) == "-":
        raw = sys.stdin.buffer.read()
        try:
            text = raw.decode()
        except UnicodeDecodeError as exc:
            raise SceneError(
                "<stdin>", "(document)", f"is not UTF-8 text (byte {exc.start}): a YAML document is text"
            ) from None
        return scene_from_dict(parse_yaml(text, "<stdin>"), "<stdin>", base_dir=Path.cwd())
    return load_scene(scene_path)


@app.command()
def perceive(
    scene_path: Path = typer.Argument(..., metavar="SCENE.yaml", help="the true scene: rendered, and scored against"),
    pose: int | None = typer.Option(None, "--pose", help="robot pose candidate to look from (default the start)"),
    cloud: Path | None = typer.Option(
        None,
        "--cloud",
        help="perceive this recorded cloud (PLY / PCD, head optical frame at --pose) instead of rendering",
    ),
    seed: int = typer.Option(0, "--seed", help="seed of the sensor noise and the RANSAC fits"),
    noise: bool = typer.Option(True, "--noise/--no-noise", help="sensor noise on the rendered cloud"),
    prior_margin: float = typer.Option(
        0.08, "--prior-margin", help="the rough workspace prior: the true cell grown by this, m"
    ),
) -> None:
    """Perceive the shelf from one head cloud and print the recovered scene (tamp-scene/1 YAML) on stdout;
    a table of its errors against the truth goes to stderr."""
    import time

    import numpy as np
    import yaml

    from perception.render import TARGET_RGB, SensorNoise, T_world_optical, camera_for, render_items
    from perception.workspace import WorkspacePrior
    from perception.world_model import observe, scene_from_observation, target_model
    from tamp.problem import build_problem
    from tamp.world import load_scene, scene_to_dict

    try:
        truth = load_scene(scene_path)
        problem = build_problem(truth)
        poses = problem.robot_poses
        k = poses.start if pose is None else pose
        if not 0 <= k < len(poses.poses):
            raise SceneError("--pose", "value", f"must be a robot pose candidate 0..{len(poses.poses) - 1}")
        cam = truth.robot.head_camera
        T = T_world_optical(cam, poses.poses[k])
        target = (truth.target.shape, truth.target.pose) if truth.target.pose is not None else None
        sensor = camera_for(
            cam, truth.workspace, render_items([(o.id, o.shape, o.pose) for o in truth.objects], target)
        )
        if cloud is not None:
            from perception.pointcloud import read_cloud

            if not cloud.is_file():
                raise SceneError(cloud, "(file)", "does not exist")
            pts, rgb = read_cloud(str(cloud))
            if len(pts) == 0:
                raise SceneError(cloud, "(points)", "holds no points")
            pts = pts @ T[:3, :3].T + T[:3, 3]
        else:
            frame = sensor.render(T, np.random.default_rng(seed), SensorNoise() if noise else None)
            pts, rgb, _ = frame.world_points(T)
        start = time.perf_counter()
        model = target_model(
            truth.workspace, truth.target.shape, TARGET_RGB, sensor, T_world_optical(cam, poses.poses[poses.start])
        )
        obs = observe(
            pts,
            rgb.astype(float),
            T[:3, 3],
            WorkspacePrior.around(truth.workspace, prior_margin),
            truth.workspace.voxel_m,
            model,
            truth.target.shape,
            np.random.default_rng(seed),
            truth.robot.planning.yaw_step_deg,
        )
        elapsed = time.perf_counter() - start
        scene = scene_from_observation(obs, truth, name=f"{truth.name}-perceived")
    except TampError as exc:
        _fail(exc)
        return
    sys.stdout.write(yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None))
    _print_perception_errors(truth, scene, obs, elapsed)


def _print_perception_errors(truth, scene, obs, elapsed_s: float) -> None:
    from perception.evaluation import match_objects

    table = Table(title=f"perceived in {elapsed_s * 1000:.0f} ms; errors against the truth", title_justify="left")
    for col in ("true", "perceived", "class", "position mm", "yaw deg", "height mm"):
        table.add_column(col)
    ws_err = max(
        max(abs(a - b) for a, b in zip(scene.workspace.min_m, truth.workspace.min_m)),
        max(abs(a - b) for a, b in zip(scene.workspace.max_m, truth.workspace.max_m)),
    )
    for row in match_objects(truth, scene):
        table.add_row(
            row.true_id,
            row.perceived_id or "-",
            row.classes,
            _mm(row.position_m),
            "-" if row.yaw_deg is None else f"{row.yaw_deg:.1f}",
            _mm(row.height_m),
        )
    err.print(table)
    err.print(f"workspace bounds: worst error {ws_err * 1000:.1f} mm", highlight=False)


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1000:.1f}"


def _emit_plan(plan, json_path: str | None, no_timing: bool) -> None:
    """The plan JSON to stdout (`--json -`), or to a file and the readable plan on stdout."""
    text = plan.to_json(timing=not no_timing)
    if json_path == "-":
        sys.stdout.write(text)
        return
    if json_path is not None:
        Path(json_path).write_text(text)
    _print_plan(plan)


def _print_plan(result) -> None:
    s = result.stats
    if not result.success:
        out.print(f"[bold red]no plan[/] for scene {result.scene}: {result.reason}", highlight=False)
    elif result.expected_time_s is None:
        out.print(
            f"[bold]scene {result.scene}[/], planner {result.planner}: the target is in view; the grasp plan alone",
            highlight=False,
        )
    else:
        out.print(
            f"[bold]scene {result.scene}[/], planner {result.planner}: expected time to find the target "
            f"{result.expected_time_s:.1f} s",
            highlight=False,
        )
    if result.partial:
        out.print(
            f"the search's most revealing path ({result.partial_revealed:.0%} of the hidden poses):", highlight=False
        )
    for i, a in enumerate(result.actions or result.partial, start=1):
        what = {
            "move": f"Move to pose {a.robot_pose}",
            "grasp_place": f"Grasp {a.object} at pose {a.robot_pose}, observe, place it at {list(a.to_pose or [])}",
            "push_aside": f"Push {a.object} {a.direction} to {list(a.to_pose or [])}",
        }[a.type]
        seen = (
            "target found"
            if result.found and result.found["after_action"] == i
            else f"revealed {a.revealed:.0%} of the hidden poses"
        )
        out.print(
            f"  {i:2d}. {what}  ({a.time_s:.1f} s, at {a.cumulative_time_s:.1f} s)\n      Observe: {seen}",
            highlight=False,
        )
    if result.grasp is not None:
        g = result.grasp
        if g["success"]:
            out.print(f"then grasp in {g['time_s']:.1f} s (done at {g['total_time_s']:.1f} s):", highlight=False)
            for a in g["actions"]:
                where = (
                    f"to pose {a['robot_pose']}"
                    if a["type"] == "move"
                    else f"{a.get('object', '')} from pose {a['robot_pose']}"
                )
                out.print(f"      {a['type']} {where} ({a['time_s']:.1f} s)", highlight=False)
        else:
            out.print(f"grasp: no plan ({g['reason']})", highlight=False)
    if "nodes_expanded" not in s:
        return
    out.print(
        f"[dim]{s['nodes_expanded']} nodes expanded, {s['nodes_generated']} generated, branching "
        f"{s['branching_factor']:.1f}, "
        f"N_HT {s['hidden_poses']}, {s['motion_plans']} motion plans, planned in {s['planning_time_s']:.2f} s[/]",
        highlight=False,
    )


def _describe(shape: object) -> str:
    from tamp.geometry import Box, Cylinder

    if isinstance(shape, Cylinder):
        return f"cylinder r={shape.radius_m:g} h={shape.height_m:g}"
    if isinstance(shape, Box):
        return "box " + "x".join(f"{s:g}" for s in shape.size_m)
    return f"prism {len(shape.footprint_m)} vertices h={shape.height_m:g}"


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":
    main()
