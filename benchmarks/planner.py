"""Planner results on the nine shipped scenes, fixed (thesis) action times.

For each scene and planner: success, planning time, expected time to find the target,
nodes expanded and branching factor. Run: `.venv/bin/python benchmarks/planner.py [LIMIT_S]`.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def main() -> None:
    limit = float(sys.argv[1]) if len(sys.argv) > 1 else 60.0
    print(f"time limit {limit:g} s per plan")
    print(
        f"{'scene':6} {'planner':9} {'ok':3} {'plan s':>7} {'E[T] s':>8} {'actions':>7} {'expanded':>8} "
        f"{'branching':>9}"
    )
    for path in sorted((ROOT / "configs" / "scenes").glob("*.yaml")):
        scene = load_scene(path)
        for planner in ("proposed", "greedy"):
            p = plan_scene(scene, PlanOptions(planner=planner, time_limit_s=limit))
            s = p.stats
            e = f"{p.expected_time_s:8.1f}" if p.success else f"{'-':>8}"
            print(
                f"{scene.name:6} {planner:9} {'yes' if p.success else 'no':3} {s['planning_time_s']:7.2f} {e} "
                f"{len(p.actions):7d} {s['nodes_expanded']:8d} {s['branching_factor']:9.1f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
