"""A* alone against A* with the weighted fallback (`PlanOptions.fallback_weight`) on the random
suite's draws, fixed times, the robot file's rule: planning time, expansions, expected time.

Run: .venv/bin/python benchmarks/fallback.py [--draws 0] [--limit 120] [--weight 3]
A* alone has the whole limit; with the fallback, A* has half and weighted A* the rest.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tamp.benchmark import trial_scene  # noqa: E402
from tamp.heap import settled_heap  # noqa: E402
from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.random_cells import suite_scene  # noqa: E402
from tamp.robot_file import load_robot  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--draws", default="0", help="random suite draws (seed 0), comma-separated")
    ap.add_argument("--limit", type=float, default=120.0, help="planning time limit, s")
    ap.add_argument("--weight", type=float, default=3.0, help="the fallback's heuristic weight")
    args = ap.parse_args()
    robot = load_robot(ROOT / "configs/robots/ario.yaml")
    print("| draw | search | success | planning s | expansions | expected time s | weight that answered |")
    print("|---|---|---|---|---|---|---|")
    for draw in (int(d) for d in args.draws.split(",")):
        scene = trial_scene(suite_scene(robot, draw, 0), draw, 0, "search")
        for label, weight in (("A*", None), (f"A*, then weighted {args.weight:g}", args.weight)):
            with settled_heap():
                plan = plan_scene(scene, PlanOptions(time_limit_s=args.limit, fallback_weight=weight))
            s = plan.stats
            expected = "-" if plan.expected_time_s is None else f"{plan.expected_time_s:.1f}"
            print(
                f"| {draw} | {label} | {plan.success} | {s['planning_time_s']:.2f} | {s['nodes_expanded']} | "
                f"{expected} | {s['heuristic_weight']} |",
                flush=True,
            )


if __name__ == "__main__":
    main()
