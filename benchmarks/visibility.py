"""Visibility and hidden-pose timings on the shipped scenes.

Reports, per scene and over all, the median time of:
- one view + reveal evaluation for one robot pose and one object configuration, with the
  objects' shadows cached, as voxel arrays (`VisibilityModel.view`) and as the search makes it
  (`tamp.reveal.RevealModel`: integer bitsets over the reveal band);
- the same with a cold cache (a configuration never seen: every object's shadow computed);
- building HT from the start view.
Run: `make bench` or `.venv/bin/python benchmarks/visibility.py`.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tamp.hidden import possible_target_poses  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.reveal import RevealModel  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def _median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    rows = []
    for path in sorted((ROOT / "configs" / "scenes").glob("*.yaml")):
        scene = load_scene(path)
        problem = build_problem(scene)
        objects = problem.objects()
        vis, ht = problem.visibility, problem.hidden
        n_poses = len(problem.robot_poses.poses)

        def warm() -> None:
            for r in range(n_poses):
                ht.revealed_bits(vis.view(r, objects).visible)

        warm()
        t_warm = _median_time(warm, 200) / n_poses

        def cold() -> None:
            vis.clear_cache()
            ht.revealed_bits(vis.view(1, objects).visible)

        t_cold = _median_time(cold, 20)
        bits = RevealModel(vis, ht)

        def warm_bits() -> None:
            for r in range(n_poses):
                bits.reveal_bits(r, objects)

        warm_bits()
        t_bits = _median_time(warm_bits, 200) / n_poses
        t_ht = _median_time(
            lambda: possible_target_poses(scene.workspace, scene.target.shape, problem.start_view.unknown, 5.0), 50
        )
        rows.append((scene.name, ht.n, t_warm, t_bits, t_cold, t_ht))
    print(
        f"{'scene':6} {'N_HT':>5} {'view+reveal (cached) ms':>24} {'bitset view+reveal ms':>22} "
        f"{'view+reveal (cold) ms':>22} {'build HT ms':>12}"
    )
    for name, n, w, b, c, h in rows:
        print(f"{name:6} {n:5d} {w * 1e3:24.3f} {b * 1e3:22.3f} {c * 1e3:22.2f} {h * 1e3:12.3f}")
    med = lambda i: statistics.median(r[i] for r in rows) * 1e3  # noqa: E731
    print(f"{'median':6} {'':5} {med(2):24.3f} {med(3):22.3f} {med(4):22.2f} {med(5):12.3f}")


if __name__ == "__main__":
    main()
