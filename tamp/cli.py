"""The `tamp` command (spec/cli.md). The only module in tamp/ that prints, exits or wires packages."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.console import Console
from rich.table import Table

from tamp.errors import SceneError, TampError

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Find and grasp a hidden object in a shelf (ario-tamp).")
out = Console()
err = Console(stderr=True)

EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_RUNTIME = 1, 2, 3


@app.callback()
def _root() -> None:
    """Find and grasp a hidden object in a shelf (ario-tamp)."""


def _fail(exc: TampError) -> None:
    err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT if isinstance(exc, SceneError) else EXIT_RUNTIME)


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
        f"workspace {ws.min_m} .. {ws.max_m} m, voxel {ws.voxel_m * 100:g} cm, grid {nx}x{ny}x{nz}; robot {scene.robot.name}",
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
    out.print(f"target: {_describe(scene.target.shape)}" + ("" if scene.target.pose is None else f", true pose {scene.target.pose.as_list()}"), highlight=False)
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
