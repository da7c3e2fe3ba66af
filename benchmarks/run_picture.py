"""A picture of a recorded run, drawn from its MCAP file alone: a top view of the shelf with the
world model of every view (earlier views faded), the base at each view, the target where it was
seen; below, the runtime's phases along robot time.

Run: .venv/bin/tamp simulate configs/scenes/a.yaml --record /tmp/a.mcap
     .venv/bin/python benchmarks/run_picture.py /tmp/a.mcap docs/run-a.png
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bridge.recording import read_log  # noqa: E402
from tamp.geometry import footprint_polygon  # noqa: E402
from tamp.world import scene_from_dict  # noqa: E402

PHASE_COLOURS = {
    "observe": "#9ecae1",
    "plan": "#fdae6b",
    "act": "#74c476",
    "check": "#bcbddc",
    "done": "#31a354",
    "fault": "#de2d26",
}


def main(log_path: str, out: str) -> None:
    log = read_log(log_path)
    views = [log.decode(m) for m in log.topic("/tamp/view")]
    worlds = [scene_from_dict(log.decode(m), f"{log_path}:/tamp/world") for m in log.topic("/tamp/world")]
    fig, (ax, tl) = plt.subplots(2, 1, figsize=(9, 8.5), gridspec_kw={"height_ratios": [4, 1]})
    ws = worlds[0].workspace
    (x0, y0, _), (x1, y1, _) = ws.min_m, ws.max_m
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=2, color="#8c6d31"))
    for k, world in enumerate(worlds):
        alpha = 0.15 + 0.85 * (k + 1) / len(worlds)
        last = k == len(worlds) - 1
        for o in world.objects:
            ax.add_patch(
                Polygon(
                    footprint_polygon(o.shape, o.pose),
                    closed=True,
                    fc="#4292c6" if last else "none",
                    ec="#08519c",
                    alpha=alpha,
                    lw=1,
                )
            )
            if last:
                ax.annotate(o.id, (o.pose.x_m, o.pose.y_m), fontsize=7, ha="center", va="center", color="white")
        if world.target.pose is not None:
            ax.add_patch(
                Polygon(
                    footprint_polygon(world.target.shape, world.target.pose),
                    closed=True,
                    fc="#e31a1c",
                    ec="#99000d",
                    alpha=alpha,
                )
            )
    at: dict[tuple, list[int]] = {}
    for k, v in enumerate(views):
        at.setdefault(tuple(round(c, 2) for c in v["base"]), []).append(k)
    for (x, y, yaw), ks in at.items():
        ax.arrow(x, y, 0.12 * np.cos(np.radians(yaw)), 0.12 * np.sin(np.radians(yaw)), width=0.006, color="#54278f")
        ax.annotate(
            "views " + ", ".join(map(str, ks)) if len(ks) > 1 else f"view {ks[0]}",
            (x, y),
            fontsize=7,
            xytext=(-10, 8),
            textcoords="offset points",
        )
    ax.set_aspect("equal")
    ax.set_xlim(-0.25, x1 + 0.05)
    ax.set_ylim(y0 - 0.1, y1 + 0.1)
    ax.set_xlabel("x, m (world = the base at the first view)")
    ax.set_ylabel("y, m")
    found = next(
        (log.decode(m)["text"] for m in log.topic("/tamp/events") if "target found" in log.decode(m)["text"]), None
    )
    ax.set_title(
        f"run on {worlds[0].name}: {len(views)} views, world model of each (faded: earlier); target in red"
        + (f"\n{found}" if found else ""),
        fontsize=9,
    )
    status = [(m.log_time_ns / 1e9, log.decode(m)) for m in log.topic("/tamp/status")]
    end = status[-1][0] if status else 1.0
    for (t, s), nxt in zip(status, status[1:] + [(end + max(end * 0.01, 0.2), None)]):
        tl.barh(0, nxt[0] - t, left=t, color=PHASE_COLOURS.get(s["phase"], "#cccccc"), edgecolor="white")
        if s["phase"] == "act" and nxt[0] - t > end * 0.08:
            words = (s["action"] or "").replace(" and place it at", ", place at").split(" ")
            tl.text(
                t + (nxt[0] - t) / 2,
                0,
                "\n".join(" ".join(words[i : i + 3]) for i in range(0, len(words), 3)),
                ha="center",
                va="center",
                fontsize=6,
            )
    for phase, colour in PHASE_COLOURS.items():
        tl.barh(0, 0, color=colour, label=phase)
    tl.legend(ncol=6, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, 1.45))
    tl.set_yticks([])
    tl.set_xlabel("robot time, s")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
