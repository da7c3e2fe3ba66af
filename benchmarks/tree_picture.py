"""Draw a scene's search tree (the data `tamp plan --rrd` records) as a PNG for the README.

Run: .venv/bin/python benchmarks/tree_picture.py configs/scenes/c.yaml docs/search-tree-c.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.viz import TreeRecorder  # noqa: E402
from tamp.planner import PlanOptions, plan_scene  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.world import load_scene  # noqa: E402


def main(scene_path: str, out: str) -> None:
    scene = load_scene(scene_path)
    problem = build_problem(scene)
    tree = TreeRecorder()
    plan = plan_scene(scene, PlanOptions("proposed", "fixed", 60.0, 20, 0), on_expand=tree, problem=problem)
    parent = {nid: p for nid, p, *_ in tree.nodes}
    depth: dict[int, int] = {}
    for nid, p, *_ in tree.nodes:
        depth[nid] = depth.get(p, -1) + 1
    by_depth: dict[int, list[int]] = {}
    for nid, *_ in tree.nodes:
        by_depth.setdefault(depth[nid], []).append(nid)
    pos = {nid: (k - (len(ids) - 1) / 2, -d) for d, ids in by_depth.items() for k, nid in enumerate(ids)}
    path, n = set(), tree.goal
    while n is not None and n in parent:
        path.add(n)
        n = parent[n] if parent[n] >= 0 else None
    fig, ax = plt.subplots(figsize=(12, 5))
    for nid, p, *_ in tree.nodes:
        if p >= 0 and p in pos:
            on = nid in path and p in path
            ax.plot(
                [pos[p][0], pos[nid][0]],
                [pos[p][1], pos[nid][1]],
                color="#d01f2a" if on else "#b0b0b0",
                lw=2.0 if on else 0.6,
                zorder=2 if on else 1,
            )
    for nid, _p, label, g, h, revealed in tree.nodes:
        frac = revealed / problem.hidden.n
        ax.scatter(
            *pos[nid],
            s=40 if nid in path else 10,
            color=plt.cm.viridis(frac),
            zorder=3,
            edgecolors="#d01f2a" if nid in path else "none",
        )
        if nid in path:
            ax.annotate(
                f"{label}\ng {g:.0f} h {h:.0f} r {frac:.0%}",
                pos[nid],
                fontsize=7,
                xytext=(6, 0),
                textcoords="offset points",
            )
    ax.set_title(
        f"scene {scene.name}: {len(tree.nodes)} nodes (colour: revealed fraction), the plan in red; expected time "
        f"{plan.expected_time_s:.0f} s"
    )
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
