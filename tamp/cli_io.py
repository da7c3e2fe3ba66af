"""What the `tamp` commands share: the consoles and exit codes, the checks of their options,
reading scene arguments, printing plans, and failing with one clear line."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.console import Console

from tamp.errors import LogError, SceneError, TampError

out = Console(soft_wrap=True)
err = Console(stderr=True)

EXIT_NO_PLAN, EXIT_BAD_INPUT, EXIT_RUNTIME = 1, 2, 3


def check_limits(time_limit_s: float | None, max_actions: int | None = None, max_expansions: int | None = None) -> None:
    """Planning limits must be positive (and finite, for the time): one clear line, exit 2."""
    import math

    if time_limit_s is not None and not (math.isfinite(time_limit_s) and time_limit_s > 0):
        fail(SceneError("--time-limit", "value", f"must be a positive number of seconds, got {time_limit_s:g}"))
    for name, value in (("--max-actions", max_actions), ("--max-expansions", max_expansions)):
        if value is not None and value < 1:
            fail(SceneError(name, "value", f"must be at least 1, got {value}"))


def check_reveal_area(area_m2: float | None) -> None:
    """The reveal rule's area is 0 (the thesis's rule) up to 0.01 m^2, as in the robot file."""
    import math

    if area_m2 is not None and not (math.isfinite(area_m2) and 0.0 <= area_m2 <= 0.01):
        fail(SceneError("--reveal-min-area", "value", f"must be 0 to 0.01 m^2, got {area_m2:g}"))


def check_physics(physics: str) -> None:
    if physics not in ("kinematic", "mujoco"):
        fail(SceneError("--physics", "value", f"must be kinematic or mujoco, got {physics!r}"))


def check_speed(speed: float) -> None:
    """A simulation speed must be a positive, finite factor: one clear line, exit 2."""
    import math

    if not (math.isfinite(speed) and speed > 0):
        fail(
            SceneError("--speed", "value", f"must be a positive number of simulated seconds per second, got {speed:g}")
        )


def fail(exc: TampError) -> None:
    err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
    raise typer.Exit(EXIT_BAD_INPUT if isinstance(exc, (SceneError, LogError)) else EXIT_RUNTIME)


def load_sim_scene(scene_path: Path):
    """A scene the simulator can hold as its true world: the target's pose is required."""
    from tamp.world import load_scene

    scene = load_scene(scene_path)
    if scene.target.pose is None:
        raise SceneError(scene_path, "target.pose", "the simulator needs the target's true pose")
    return scene


def load_scene_arg(scene_path: Path):
    """A scene from a file, or from stdin for `-`."""
    from tamp.config_files import parse_yaml
    from tamp.world import load_scene, scene_from_dict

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


def emit_plan(plan, json_path: str | None, no_timing: bool) -> None:
    """The plan JSON to stdout (`--json -`), or to a file and the readable plan on stdout."""
    text = plan.to_json(timing=not no_timing)
    if json_path == "-":
        sys.stdout.write(text)
        return
    if json_path is not None:
        Path(json_path).write_text(text)
    print_plan(plan)


def print_plan(result) -> None:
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


def describe_shape(shape: object) -> str:
    from tamp.geometry import Box, Cylinder

    if isinstance(shape, Cylinder):
        return f"cylinder r={shape.radius_m:g} h={shape.height_m:g}"
    if isinstance(shape, Box):
        return "box " + "x".join(f"{s:g}" for s in shape.size_m)
    return f"prism {len(shape.footprint_m)} vertices h={shape.height_m:g}"
