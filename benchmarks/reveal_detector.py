"""Where perception's detector recognises a target seen in part, against the planner's reveal rule.

A target stands behind a bottle on the camera's line of sight, moved sideways in 5 mm steps from
fully hidden to fully in view, for three target sizes and every robot pose candidate of scene h's
cell. Each row: the footprint cells the planner's model sees above half the target's height, the
renderer's target pixels, and in how many of three noisy renders perception recognised the
target. The summary counts, for the thesis's rule (one seen cell) and for the robot file's
`reveal_min_area_m2`, the poses the rule calls revealed that the detector missed (the planner would
look there and stop searching) and the poses the detector found that the rule does not count.

    .venv/bin/python benchmarks/reveal_detector.py [--renders 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from perception.render import TARGET_RGB, SensorNoise, T_world_optical, camera_for, render_items  # noqa: E402
from perception.workspace import WorkspacePrior  # noqa: E402
from perception.world_model import observe, target_model  # noqa: E402
from tamp.footprint_distance import footprint_overlap_m  # noqa: E402
from tamp.geometry import Cylinder, Pose2  # noqa: E402
from tamp.hidden import footprint_offsets  # noqa: E402
from tamp.problem import build_problem  # noqa: E402
from tamp.world import load_scene  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
TARGETS = (Cylinder(0.016, 0.08), Cylinder(0.025, 0.10), Cylinder(0.033, 0.12))
"""3.2, 5 and 6.6 cm wide, radius and height in m."""


def sweep(renders: int):
    """Rows (target, robot pose, lateral m, seen cells, pixels, detections) over the sweep."""
    truth = load_scene(ROOT / "configs" / "scenes" / "h.yaml")
    base = dataclasses.replace(truth, objects=(truth.objects[1],))  # the middle bottle alone
    cam = base.robot.head_camera
    ws = base.workspace
    xs, ys = ws.centres(0), ws.centres(1)
    bottle = base.objects[0]
    for shape in TARGETS:
        scene = dataclasses.replace(base, target=dataclasses.replace(base.target, shape=shape, pose=None))
        problem = build_problem(scene)
        poses = problem.robot_poses
        band = problem.hidden.band
        offsets = footprint_offsets(shape, 0.0, ws.voxel_m)
        for r in range(len(poses.poses)):
            T = T_world_optical(cam, poses.poses[r])
            visible = problem.visibility.view(r, problem.objects()).visible[:, :, band]
            centre = problem.visibility.camera_centre(r)[:2]
            ahead = np.array([bottle.pose.x_m, bottle.pose.y_m]) - centre
            ahead /= np.linalg.norm(ahead)
            side = np.array([-ahead[1], ahead[0]])
            for lateral_m in np.round(np.arange(-0.07, 0.0701, 0.005), 3):
                x, y = np.array([bottle.pose.x_m, bottle.pose.y_m]) + 0.09 * ahead + lateral_m * side
                ix, iy = int(np.argmin(abs(xs - x))), int(np.argmin(abs(ys - y)))
                pose = Pose2(float(xs[ix]), float(ys[iy]), 0.0)
                cx, cy = ix + offsets[:, 0], iy + offsets[:, 1]
                if cx.min() < 0 or cy.min() < 0 or cx.max() >= len(xs) or cy.max() >= len(ys):
                    continue
                if footprint_overlap_m(shape, pose, bottle.shape, bottle.pose) > 0.001:
                    continue
                seen = int(visible[cx, cy].any(axis=1).sum())
                items = render_items([(bottle.id, bottle.shape, bottle.pose)], (shape, pose))
                sensor = camera_for(cam, ws, items)
                model = target_model(ws, shape, TARGET_RGB, sensor, T)
                detections, pixels = 0, 0
                for seed in range(renders):
                    frame = sensor.render(T, np.random.default_rng(seed), SensorNoise())
                    pts, rgb, labels = frame.world_points(T)
                    pixels = int((labels == sensor.names.index("target")).sum())
                    obs = observe(
                        pts,
                        rgb.astype(float),
                        T[:3, 3],
                        WorkspacePrior.around(ws, 0.08),
                        ws.voxel_m,
                        model,
                        shape,
                        np.random.default_rng(seed),
                        workspace=ws,
                    )
                    detections += obs.target_index is not None
                yield shape, r, float(lateral_m), seen, len(offsets), pixels, detections


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--renders", type=int, default=3, help="noisy renders per placement")
    args = parser.parse_args()
    robot = load_scene(ROOT / "configs" / "scenes" / "h.yaml").robot
    area = robot.planning.reveal_min_area_m2
    wanted = max(1, math.ceil(area / 0.01**2 - 1e-9))
    rows = list(sweep(args.renders))
    print(report(rows, args.renders, area, wanted))


def report(rows: list, renders: int, area_m2: float, wanted: int) -> str:
    """The partly seen rows, recognition by seen cells, and each rule's false reveals, as markdown."""
    lines = [
        "| target (diameter x height, cm) | robot pose | sideways, cm | seen cells / footprint | pixels | detected |",
        "|---|---|---|---|---|---|",
    ]
    for shape, r, lateral, seen, total, pixels, det in rows:
        if 0 < seen < total:  # the partly seen rows; hidden and whole ones only enter the summaries
            size = f"{200 * shape.radius_m:.1f} x {100 * shape.height_m:.0f}"
            lines.append(f"| {size} | {r} | {100 * lateral:+.1f} | {seen} / {total} | {pixels} | {det}/{renders} |")
    lines += ["", "| seen cells | placements | renders recognised |", "|---|---|---|"]
    for cells in sorted({row[3] for row in rows if row[3] <= 12}):
        hits = [row[6] for row in rows if row[3] == cells]
        lines.append(f"| {cells} | {len(hits)} | {sum(hits)} / {renders * len(hits)} |")
    lines += [
        "",
        "| rule | revealed, the detector missed it in some render | recognised in every render, not revealed |",
        "|---|---|---|",
    ]
    for name, need in (("thesis (1 cell)", 1), (f"reveal_min_area_m2 = {area_m2} ({wanted} cells)", wanted)):
        revealed = [row[3] > 0 and row[3] >= min(need, row[4]) for row in rows]
        false_reveal = sum(1 for row, rev in zip(rows, revealed) if rev and row[6] < renders)
        missed = sum(1 for row, rev in zip(rows, revealed) if not rev and row[6] == renders)
        lines.append(f"| {name} | {false_reveal} of {len(rows)} | {missed} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
