"""The `tamp` command (spec/cli.md): the planning commands here, the robot's in `tamp.cli_run`,
those working from files in `tamp.cli_offline`. The cli modules are the only ones in tamp/ that
print, exit or wire packages."""

from __future__ import annotations

import gc
import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from tamp import cli_offline, cli_run
from tamp.cli_io import (
    EXIT_NO_PLAN,
    check_limits,
    check_reveal_area,
    describe_shape,
    emit_plan,
    err,
    fail,
    load_scene_arg,
    out,
)
from tamp.errors import SceneError, TampError

app = typer.Typer(
    add_completion=False, no_args_is_help=True, help="Find and grasp a hidden object in a shelf (ario-tamp)."
)


@app.callback()
def _root() -> None:
    """Find and grasp a hidden object in a shelf (ario-tamp)."""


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
        fail(exc)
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
        objects.add_row(
            o.id, describe_shape(o.shape), f"{o.pose.x_m:.3f}", f"{o.pose.y_m:.3f}", f"{o.pose.yaw_deg:g}", kind
        )
    out.print(objects)
    out.print(
        f"target: {describe_shape(scene.target.shape)}"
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
    reveal_min_area: float | None = typer.Option(
        None,
        "--reveal-min-area",
        help="footprint area a view must see to reveal a possible target pose, m^2 (0: the thesis's one voxel; "
        "default: the robot file's reveal_min_area_m2)",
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
        fail(SceneError("--planner", "value", f"must be one of {', '.join(PLANNERS)}"))
    if times not in ("motion", "fixed"):
        fail(SceneError("--times", "value", "must be motion or fixed"))
    if reach not in ("corridor", "coal"):
        fail(SceneError("--reach", "value", "must be corridor or coal"))
    check_limits(time_limit, max_actions, max_expansions)
    check_reveal_area(reveal_min_area)
    try:
        scene = load_scene_arg(scene_path)
        if reveal_min_area is not None:
            scene = scene.with_reveal_min_area(reveal_min_area)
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
        fail(exc)
        return
    progress = _Progress(err) if sys.stderr.isatty() else None
    tree = None
    if rrd is not None:
        from bridge.viz import TreeRecorder

        tree = TreeRecorder()
    observers = [o for o in (progress, tree) if o is not None]
    on_expand = (lambda event: [o(event) for o in observers]) if observers else None
    from tamp.heap import settled_heap

    with settled_heap():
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
    emit_plan(result, json_path, no_timing)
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
    reveal_min_area: float | None = typer.Option(
        None,
        "--reveal-min-area",
        help="footprint area a view must see to reveal a possible target pose, m^2 (0: the thesis's one voxel; "
        "default: the robot file's reveal_min_area_m2)",
    ),
    suite: str = typer.Option(
        "shipped",
        "--suite",
        help="shipped (the scenes' seeded re-placements) or random (--trials draws of random cells, tamp.random_cells)",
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
    min_workers: int = typer.Option(
        1, "--workers", min=1, help="with --via zenoh: wait for this many planner workers before the first trial"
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
        fail(
            SceneError(
                "--planners", "value", f"unknown planner {bad[0] if bad else '(none)'}; use proposed, greedy, astar"
            )
        )
    if mode not in ("search", "grasp"):
        fail(SceneError("--mode", "value", "must be search or grasp"))
    check_limits(time_limit, max_actions, max_expansions)
    check_reveal_area(reveal_min_area)
    for name, value in (("--trials", trials), ("--jobs", jobs)):
        if value < 1:
            fail(SceneError(name, "value", f"must be at least 1, got {value}"))
    if mode == "grasp":
        names = [p for p in names if p != "greedy"] or ["proposed"]
    paths = scenes or sorted((CONFIG_DIR / "scenes").glob("*.yaml"))
    try:
        for p in paths:
            load_scene(p)
    except TampError as exc:
        fail(exc)
    if via not in ("local", "zenoh"):
        fail(SceneError("--via", "value", "must be local or zenoh"))
    if via == "zenoh" and mode != "search":
        fail(SceneError("--via", "value", "zenoh workers run --mode search only"))
    if suite not in ("shipped", "random"):
        fail(SceneError("--suite", "value", "must be shipped or random"))
    if suite == "random" and (scenes or mode != "search" or via != "local"):
        fail(
            SceneError("--suite", "value", "random draws its own cells: no SCENE arguments, --mode search, --via local")
        )
    if via == "zenoh" and reveal_min_area is not None:
        fail(
            SceneError(
                "--via", "value", "zenoh workers plan under their robot file's reveal rule: drop --reveal-min-area"
            )
        )
    specs = [
        TrialSpec(str(p), t, planner, seed, time_limit, max_actions, mode, max_expansions, reveal_min_area)
        for p in paths
        for t in range(trials)
        for planner in names
    ]
    if suite == "random":
        robot_path = str(CONFIG_DIR / "robots" / "ario.yaml")
        specs = [
            TrialSpec(
                robot_path, t, planner, seed, time_limit, max_actions, mode, max_expansions, reveal_min_area, suite
            )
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
                rows = run_remote(specs, listen, connect, lambda: progress.advance(task), min_workers=min_workers)
            except TampError as exc:
                fail(exc)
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


# Commands of their own modules, registered here so `tamp --help` lists them all.
app.command("sim-driver")(cli_run.sim_driver)
app.command()(cli_run.simulate)
app.command()(cli_run.run)
app.command()(cli_offline.replan)
app.command()(cli_offline.perceive)


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:
        err.print("interrupted")
        sys.exit(130)
    finally:
        # The process ends here and its memory goes back to the OS as a whole: frozen objects are
        # left out of the interpreter's final garbage collection, which otherwise walks every
        # cached corridor and view (a quarter of a second after a short plan). Not after OMPL ran:
        # its bindings (nanobind) count what the final collection did not free and print every
        # such object to stderr as a leak.
        if "ompl" not in sys.modules:
            gc.freeze()


if __name__ == "__main__":
    main()
