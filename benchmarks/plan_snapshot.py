"""The plans a change must keep: every shipped scene's plan JSON (fixed times) and budgeted
trials' plans (proposed and exhaustive A*), written without timing so that two commits' outputs
compare byte for byte.

Run: `.venv/bin/python benchmarks/plan_snapshot.py OUT_DIR [--trials 3] [--budget 200] [--reveal-min-area M2]`, once per
commit (from a worktree of the other commit with PYTHONPATH set to it), then
`diff -rq BEFORE_DIR AFTER_DIR`: no output means no plan changed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tamp.benchmark import trial_scene  # noqa: E402
from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="directory for the plan JSON files")
    ap.add_argument("--trials", type=int, default=3, help="seeded re-placements per scene (seed 0)")
    ap.add_argument("--budget", type=int, default=200, help="node budget of each trial's search")
    ap.add_argument(
        "--reveal-min-area",
        type=float,
        default=None,
        help="the reveal rule, m^2 (0: the thesis's); default the robot's",
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for path in sorted((ROOT / "configs" / "scenes").glob("*.yaml")):
        base = load_scene(path)
        if args.reveal_min_area is not None:
            base = base.with_reveal_min_area(args.reveal_min_area)
        options = PlanOptions(times="fixed", time_limit_s=3600.0, max_expansions=4000)
        (args.out / f"{base.name}.json").write_text(plan_scene(base, options).to_json(timing=False))
        for t in range(args.trials):
            scene = trial_scene(base, t, 0, "search")
            for planner in ("proposed", "astar"):
                options = PlanOptions(times="fixed", planner=planner, time_limit_s=3600.0, max_expansions=args.budget)
                plan = plan_scene(scene, options)
                (args.out / f"{base.name}-{t}-{planner}.json").write_text(plan.to_json(timing=False))
        print(base.name, flush=True)


if __name__ == "__main__":
    main()
