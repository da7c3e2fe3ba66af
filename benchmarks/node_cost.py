"""Wall-clock cost of the search per generated node, per scene, and where it goes.

Each scene's benchmark trials (`tamp.benchmark.trial_scene`, seed 0) are planned with fixed
times under a node budget, so every run does the same work; the table gives the median over
trials of planning time / nodes generated. With `--profile`, one trial per scene is run
under cProfile and the share of the search's time spent in each part of a node's expansion
is printed (cProfile inflates small Python calls, so the shares are indicative).

Run: `.venv/bin/python benchmarks/node_cost.py [--trials 10] [--budget 300] [--profile]`.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tamp.benchmark import trial_scene  # noqa: E402
from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.world import load_scene  # noqa: E402

PARTS = {
    "placements": "placements",  # reach of every placement grid site
    "classes": "_acs_moved",  # accessibility class of each candidate
    "occlusion": "occlusions",  # how much each candidate hides
    "views": "reveal_bits",
    "heuristic": "heuristic",
    "corridors": "corridor_mask",  # approach corridors rasterised (cold)
    "shadows": "_shadow_grid",  # object shadows computed (cold)
    "pushes": "pushes",
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--first", type=int, default=0, help="first trial index")
    ap.add_argument("--budget", type=int, default=300, help="node budget of each search")
    ap.add_argument("--profile", action="store_true")
    args = ap.parse_args()
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    print(
        f"commit {commit}, trials {args.first}-{args.first + args.trials - 1}, budget {args.budget} expansions, fixed "
        "times"
    )
    print(f"{'scene':6} {'ms/generated':>12} {'median plan s':>13} {'median generated':>16}")
    for path in sorted((ROOT / "configs" / "scenes").glob("*.yaml")):
        base = load_scene(path)
        rows = []
        for t in range(args.first, args.first + args.trials):
            try:
                scene = trial_scene(base, t, 0, "search")
            except Exception:  # a draw the placement rules refuse: not a planner's trial
                continue
            s = plan_scene(scene, PlanOptions(time_limit_s=3600.0, max_expansions=args.budget)).stats
            rows.append(
                (1000.0 * s["planning_time_s"] / s["nodes_generated"], s["planning_time_s"], s["nodes_generated"])
            )
        print(
            f"{base.name:6} {statistics.median(r[0] for r in rows):12.2f} "
            f"{statistics.median(r[1] for r in rows):13.2f} "
            f"{statistics.median(r[2] for r in rows):16.0f}",
            flush=True,
        )
    if args.profile:
        print("\nshare of the search's time (cProfile, cumulative, trial 0):")
        print(f"{'scene':6} " + " ".join(f"{k:>11}" for k in PARTS))
        for path in sorted((ROOT / "configs" / "scenes").glob("*.yaml")):
            scene = trial_scene(load_scene(path), args.first, 0, "search")
            prof = cProfile.Profile()
            prof.enable()
            plan_scene(scene, PlanOptions(time_limit_s=3600.0, max_expansions=args.budget))
            prof.disable()
            stats = pstats.Stats(prof).stats
            total = max(v[3] for (f, _, name), v in stats.items() if name == "astar")
            shares = []
            for fn in PARTS.values():
                cum = sum(v[3] for (f, _, name), v in stats.items() if name == fn and "tamp" in f)
                shares.append(100.0 * cum / total)
            print(f"{scene.name:6} " + " ".join(f"{s:10.0f}%" for s in shares), flush=True)


if __name__ == "__main__":
    main()
