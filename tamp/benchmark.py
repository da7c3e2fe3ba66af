"""The thesis's evaluation (chapter 5): seeded re-placements of every scene, run by each planner.

`run_trial` is one pure unit of work (scene file, trial, planner -> one result row), so trials
can run in parallel processes; `summarise` and `plot` turn the rows into Table 5-2 and the
figures. Only `tamp.cli` prints.
"""

from __future__ import annotations

import dataclasses
import json
import math
import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tamp.corridor_reach import CorridorReach
from tamp.errors import TampError
from tamp.footprint_distance import footprint_distance
from tamp.geometry import canonical_pose
from tamp.grasp_planner import GraspNode, GraspSearch
from tamp.heap import settled_heap
from tamp.manipulation import ArmGeometry
from tamp.placement import PlacementFailed, random_placement
from tamp.planner import PlanOptions, fixed_times, plan_scene
from tamp.problem import build_problem
from tamp.random_cells import suite_scene
from tamp.robot_file import load_robot, with_reveal_min_area
from tamp.search import Limits, astar
from tamp.search_planner import ObjectSearch, SearchOptions
from tamp.world import Placement, Scene, Target, inside_workspace, load_scene


@dataclass(frozen=True)
class TrialSpec:
    """One unit of benchmark work."""

    scene_path: str
    trial: int
    planner: str
    seed: int
    time_limit_s: float
    max_actions: int
    mode: str = "search"
    max_expansions: int | None = None
    """Node budget of each search; None for the time limit alone."""
    reveal_min_area_m2: float | None = None
    """The reveal rule (0: the thesis's one voxel); None for the robot file's."""
    suite: str = "shipped"
    """shipped: `scene_path` re-placed for the trial; random: `scene_path` is a robot file and the
    trial is draw `trial` of the generalisation suite (`tamp.random_cells`) for `seed`."""


def trial_scene(scene: Scene, trial: int, seed: int, mode: str) -> Scene:
    """The re-placed scene of one trial: the same for every planner.

    "search": the thesis's re-placement (5.2); "grasp": the target in view (5.3).
    """
    rng = np.random.default_rng([seed, trial])
    if mode == "search":
        return random_placement(scene, rng)
    rules = scene.placement or Placement()
    placed = random_placement(
        dataclasses.replace(scene, placement=dataclasses.replace(rules, target_hidden=False)), rng
    )
    return dataclasses.replace(
        placed, target=Target(scene.target.shape, visible_target_pose(placed, rng, rules.gap_m[0]))
    )


def redraw_until(
    scene: Scene,
    trial: int,
    seed: int,
    accept: Callable[[Scene], bool],
    tries: int = 50,
    refusal: str = "the target could not be grasped even with the shelf cleared",
) -> Scene:
    """The search re-placement of a trial, drawn again until `accept` holds: the closed loop
    wants a target the robot could grasp once the shelf is cleared, as 5.3 does (one it cannot
    get at even then makes the task impossible, not hard). The first draw is trial_scene's.
    `refusal` says in the error what `accept` refused."""
    rng = np.random.default_rng([seed, trial])
    for _ in range(tries):
        placed = random_placement(scene, rng)
        if accept(placed):
            return placed
    raise PlacementFailed(f"scene {scene.name!r}, trial {trial}: in all {tries} re-placements {refusal}")


def visible_target_pose(scene: Scene, rng: np.random.Generator, gap_m: float):
    """A target pose seen from the start pose, at least `gap_m` from every object, and graspable
    from some robot pose once the shelf is cleared (thesis 5.3)."""
    problem = build_problem(dataclasses.replace(scene, target=Target(scene.target.shape, None)))
    arm = ArmGeometry.from_spec(scene.robot)
    reach = CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    grasp = GraspSearch(
        ObjectSearch(problem, fixed_times(scene.robot), reach, arm),
        scene.target.shape,
        fixed_times(scene.robot),
        reach,
        arm,
    )
    ws = scene.workspace
    objs = problem.objects()
    for _ in range(2000):
        pose = canonical_pose(rng.uniform(ws.min_m[0], ws.max_m[0]), rng.uniform(ws.min_m[1], ws.max_m[1]), 0.0)
        if not inside_workspace(ws, scene.target.shape, pose):
            continue
        if any(footprint_distance(scene.target.shape, pose, o.shape, o.pose) < gap_m for o in scene.objects):
            continue
        if problem.visibility.object_seen(
            problem.robot_poses.start, objs + [(scene.target.shape, pose)], len(objs)
        ) and grasp.graspable_somewhere(pose):
            return pose
    raise TampError(f"scene {scene.name!r}: no visible target pose found")


def run_trial(spec: TrialSpec) -> dict[str, Any]:
    """Plan one trial; the row records success, times and search statistics.

    A trial whose scene cannot be re-placed is a row with `success` false and the reason,
    not an exception: one bad trial never stops a benchmark.
    """
    row: dict[str, Any] = {
        "scene": "random" if spec.suite == "random" else Path(spec.scene_path).stem,
        "trial": spec.trial,
        "planner": spec.planner,
        "mode": spec.mode,
        "seed": spec.seed,
    }
    try:
        # The rule is the draw's too: a target is placed where some candidate pose could reveal it.
        area = spec.reveal_min_area_m2
        if spec.suite == "random":
            robot = load_robot(spec.scene_path)
            if area is not None:
                robot = with_reveal_min_area(robot, area)
            # The suite draws the cell and its objects; their arrangement is the placement rules'.
            scene = trial_scene(suite_scene(robot, spec.trial, spec.seed), spec.trial, spec.seed, spec.mode)
        else:
            base = load_scene(spec.scene_path)
            row["scene"] = base.name
            scene = trial_scene(
                base if area is None else base.with_reveal_min_area(area), spec.trial, spec.seed, spec.mode
            )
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
    if spec.mode == "search":
        options = PlanOptions(
            spec.planner, "fixed", spec.time_limit_s, spec.max_actions, spec.seed, max_expansions=spec.max_expansions
        )
        with settled_heap():  # earlier trials' caches out of this one's collections
            plan = plan_scene(scene, options)
        s = plan.stats
        row.update(
            success=plan.success,
            reason=plan.reason,
            expected_time_s=plan.expected_time_s,
            actions=len(plan.actions),
            planning_time_s=s["planning_time_s"],
            nodes_expanded=s["nodes_expanded"],
            nodes_generated=s["nodes_generated"],
            branching_factor=s["branching_factor"],
            hidden_poses=s["hidden_poses"],
            # proven, not run out of limits: poses no plan reveals, or every sequence searched by the
            # exhaustive search (the sampling and greedy planners leave actions out, so theirs proves nothing)
            no_plan_exists=not plan.success
            and (s["hidden_poses_never_revealed"] > 0 or (s["limit"] is None and spec.planner == "astar")),
        )
        return row
    with settled_heap():
        row.update(_grasp_trial(scene, spec))
    return row


def _grasp_trial(scene: Scene, spec: TrialSpec) -> dict[str, Any]:
    problem = build_problem(dataclasses.replace(scene, target=Target(scene.target.shape, None)))
    arm = ArmGeometry.from_spec(scene.robot)
    timer = fixed_times(scene.robot)
    reach = CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    search = ObjectSearch(problem, timer, reach, arm, SearchOptions(placement_step_m=PlanOptions().placement_step_m))
    gs = GraspSearch(search, scene.target.shape, timer, reach, arm, sampling=spec.planner != "astar")
    start = GraspNode(problem.robot_poses.start, tuple(o.pose for o in scene.objects) + (scene.target.pose,))
    t0 = time.perf_counter()
    result = astar(
        gs.with_start(start), Limits(spec.time_limit_s, spec.max_actions, max_expansions=spec.max_expansions)
    )
    return {
        "success": result.success,
        "reason": result.reason,
        "grasp_time_s": sum(e.time_s for e in result.edges) if result.success else None,
        "actions": len(result.edges),
        "planning_time_s": time.perf_counter() - t0,
        "nodes_expanded": result.stats.expanded,
        "nodes_generated": result.stats.generated,
        "branching_factor": result.stats.branching_factor,
    }


def _median(values: Iterable[float]) -> float | None:
    v = [x for x in values if x is not None]
    return statistics.median(v) if v else None


def _p95(values: Iterable[float]) -> float | None:
    v = sorted(x for x in values if x is not None)
    if not v:
        return None
    return v[min(len(v) - 1, math.ceil(0.95 * len(v)) - 1)]


def _successes(rows: list[dict[str, Any]], proven: set[tuple]) -> str:
    none = sum(not r["success"] and _draw(r) in proven for r in rows)
    return f"{sum(r['success'] for r in rows)} / {len(rows)}" + (f" ({none} without a plan)" if none else "")


def _draw(row: dict[str, Any]) -> tuple:
    return (row["scene"], row["trial"], row["seed"])


def summarise(rows: list[dict[str, Any]], planners: list[str]) -> str:
    """Table 5-2 (successes per scene and planner; "k without a plan": failed trials whose draw some
    row proved to have none, `no_plan_exists`), then medians over successful trials, as Markdown."""
    scenes = sorted({r["scene"] for r in rows})
    mode = rows[0]["mode"] if rows else "search"
    time_key, time_label = (
        ("expected_time_s", "expected time s") if mode == "search" else ("grasp_time_s", "time to grasp s")
    )
    lines = ["| scene | " + " | ".join(planners) + " |", "|---|" + "---|" * len(planners)]
    # a draw one planner proved to have no plan has none for the others either
    proven = {_draw(r) for r in rows if r.get("no_plan_exists")}
    for sc in scenes + ["all"]:
        sel = [r for r in rows if sc == "all" or r["scene"] == sc]
        lines.append(
            f"| {sc} | "
            + " | ".join(_successes([r for r in sel if r["planner"] == p], proven) for p in planners)
            + " |"
        )
    lines += [
        "",
        f"| scene | planner | median planning s | p95 planning s | median ms per generated node | median {time_label} "
        "| median branching |",
        "|---|---|---|---|---|---|---|",
    ]
    for sc in scenes + ["all"]:
        for p in planners:
            ok = [r for r in rows if (sc == "all" or r["scene"] == sc) and r["planner"] == p and r["success"]]
            if not ok:
                lines.append(f"| {sc} | {p} | - | - | - | - | - |")
                continue
            per_node = _median(
                1000.0 * r["planning_time_s"] / r["nodes_generated"] for r in ok if r.get("nodes_generated")
            )
            lines.append(
                f"| {sc} | {p} | {_median(r['planning_time_s'] for r in ok):.2f} | "
                f"{_p95(r['planning_time_s'] for r in ok):.2f} | "
                f"{'-' if per_node is None else f'{per_node:.2f}'} | {_median(r[time_key] for r in ok):.1f} | "
                f"{_median(r['branching_factor'] for r in ok):.1f} |"
            )
    if "astar" in planners and "proposed" in planners:
        gaps = []
        for r in rows:
            if r["planner"] == "proposed" and r["success"]:
                a = next(
                    (
                        x
                        for x in rows
                        if x["planner"] == "astar"
                        and x["scene"] == r["scene"]
                        and x["trial"] == r["trial"]
                        and x["success"]
                    ),
                    None,
                )
                if a is not None and a[time_key]:
                    gaps.append(r[time_key] / a[time_key] - 1)
        if gaps:
            lines += [
                "",
                f"{time_label} of proposed against exhaustive A* where both finish ({len(gaps)} trials): median "
                f"{100 * _median(gaps):+.2f}%, worst {100 * max(gaps):+.2f}%",
            ]
    return "\n".join(lines) + "\n"


def plot(rows: list[dict[str, Any]], planners: list[str], out_dir: Path) -> list[Path]:
    """Box plots per scene and planner, like thesis Figures 5.3-5.5 (search) and 5.7-5.9 (grasp)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    mode = rows[0]["mode"] if rows else "search"
    metrics = [("planning_time_s", "planning time (s)", True)]
    metrics += (
        [
            ("expected_time_s", "expected time to find the target (s)", False),
            ("branching_factor", "branching factor", False),
        ]
        if mode == "search"
        else [("grasp_time_s", "time to grasp the target (s)", False)]
    )
    scenes = sorted({r["scene"] for r in rows})
    paths = []
    for key, label, log in metrics:
        fig, ax = plt.subplots(figsize=(9, 4))
        width = 0.8 / max(1, len(planners))
        plotted = False
        for k, p in enumerate(planners):
            data = [
                [r[key] for r in rows if r["scene"] == s and r["planner"] == p and r["success"] and r[key] is not None]
                for s in scenes
            ]
            pos = [i + (k - (len(planners) - 1) / 2) * width for i in range(len(scenes))]
            keep = [(d, x) for d, x in zip(data, pos) if d]
            if keep:
                bp = ax.boxplot(
                    [d for d, _ in keep],
                    positions=[x for _, x in keep],
                    widths=width * 0.9,
                    patch_artist=True,
                    manage_ticks=False,
                )
                for patch in bp["boxes"]:
                    patch.set_facecolor(f"C{k}")
                plotted = True
            ax.plot([], [], color=f"C{k}", lw=6, label=p)
        ax.set_xticks(range(len(scenes)), scenes)
        ax.set_xlabel("scene")
        ax.set_ylabel(label)
        if log and plotted:  # no successful trial: nothing to scale, an empty axis
            ax.set_yscale("log")
        ax.legend()
        ax.set_title(f"{label} ({mode} planning, successful trials)")
        fig.tight_layout()
        path = out_dir / f"{mode}_{key}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def write_rows(rows: list[dict[str, Any]], path: Path) -> None:
    with path.open("w") as f:
        for r in rows:
            f.write(json.dumps(r, sort_keys=True) + "\n")
