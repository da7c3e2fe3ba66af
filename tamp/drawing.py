"""Matplotlib drawings for people: the top view of a scene. Used by the CLI only."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from tamp.geometry import footprint_polygon  # noqa: E402
from tamp.problem import SearchProblem  # noqa: E402


def draw_top_view(problem: SearchProblem, path: str | Path) -> None:
    """Objects, boards, robot pose candidates with their view cones, and the hidden-pose density."""
    scene = problem.scene
    ws = scene.workspace
    fig, ax = plt.subplots(figsize=(7.5, 8.5))
    (x0, y0, _), (x1, y1, _) = ws.min_m, ws.max_m
    density = problem.hidden.cell_counts().astype(float)
    density[density == 0] = np.nan
    # Global frame: x into the shelf drawn upwards, y to the left drawn to the left.
    img = ax.imshow(
        density,
        origin="lower",
        extent=(y0, y1, x0, x1),
        cmap="magma_r",
        interpolation="nearest",
        alpha=0.85,
    )
    fig.colorbar(img, ax=ax, fraction=0.04, label="hidden target poses covering the cell")
    t = 0.02
    for lo, hi in (((y0 - t, x0), (y0, x1 + t)), ((y1, x0), (y1 + t, x1 + t)), ((y0 - t, x1), (y1 + t, x1 + t))):
        ax.add_patch(plt.Rectangle(lo, hi[0] - lo[0], hi[1] - lo[1], color="saddlebrown"))
    ax.plot([y0, y1], [x0, x0], color="saddlebrown", lw=1, ls=":")
    for o in scene.objects:
        poly = footprint_polygon(o.shape, o.pose)
        ax.add_patch(Polygon(poly[:, ::-1], closed=True, fc="tab:blue", ec="k", alpha=0.8))
        ax.text(o.pose.y_m, o.pose.x_m, o.id, ha="center", va="center", fontsize=7, color="white")
    if scene.target.pose is not None:
        poly = footprint_polygon(scene.target.shape, scene.target.pose)
        ax.add_patch(Polygon(poly[:, ::-1], closed=True, fc="none", ec="tab:red", ls="--", lw=1.5))
        ax.text(
            scene.target.pose.y_m,
            scene.target.pose.x_m,
            "target",
            ha="center",
            va="center",
            fontsize=7,
            color="tab:red",
        )
    cam = scene.robot.head_camera
    half_fov = math.atan2(cam.width_px / 2, cam.fx_px)
    for i, p in enumerate(problem.robot_poses.poses):
        yaw = p.yaw_rad
        ax.plot(p.y_m, p.x_m, "ks" if i == problem.robot_poses.start else "ko")
        ax.annotate(f"pose {i}", (p.y_m, p.x_m), textcoords="offset points", xytext=(6, -12), fontsize=8)
        for sgn in (-1, 1):
            a = yaw + sgn * half_fov
            ax.plot([p.y_m, p.y_m + 1.1 * math.sin(a)], [p.x_m, p.x_m + 1.1 * math.cos(a)], color="gray", lw=0.6)
        ax.arrow(p.y_m, p.x_m, 0.08 * math.sin(yaw), 0.08 * math.cos(yaw), head_width=0.015, color="k")
    ax.set_xlim(y1 + 0.12, y0 - 0.12)  # y to the left
    ax.set_ylim(-0.08, x1 + 0.06)
    ax.set_aspect("equal")
    ax.set_xlabel("y (m, to the left)")
    ax.set_ylabel("x (m, into the shelf)")
    ax.set_title(f"scene {scene.name}: N_HT = {problem.hidden.n}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
