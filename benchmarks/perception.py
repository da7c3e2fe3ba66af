"""Perception accuracy and speed on the nine scenes from every candidate pose, noise on.

Run: .venv/bin/python benchmarks/perception.py [--out docs/perception.md]
Reports object position / yaw / class errors, workspace bounds, registration over view pairs,
target detection against ground truth, relocalisation from 10 cm / 10 degree odometry errors,
and the time to perceive one 640x480 frame.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.perception.conftest import render_view  # noqa: E402
from tests.perception.test_registration_relocalize import _objects_of  # noqa: E402


def main() -> None:
    from perception.evaluation import match_objects
    from perception.registration import DatabaseObject, register
    from perception.relocalize import Relocalizer
    from perception.render import T_BODY_OPTICAL, TARGET_RGB, camera_for
    from perception.workspace import WorkspacePrior
    from perception.world_model import observe, scene_from_observation, target_model
    from tamp.geometry import Pose2
    from tamp.visibility import transform_from_xyz_rpy

    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=None)
    ap.add_argument("--reloc-trials", type=int, default=3)
    args = ap.parse_args()
    names = [p.stem for p in sorted((ROOT / "configs" / "scenes").glob("*.yaml"))]
    pos_cyl, pos_other, yaw_box, ws_err, times, classes = [], [], [], [], [], []
    target_right = target_total = 0
    pairs_right = pairs_total = 0
    reloc_m, reloc_deg, reloc_s = [], [], []
    for name in names:
        views = [render_view(name, k) for k in range(3)]
        for v in views:
            model = target_model(
                v.scene.workspace,
                v.scene.target.shape,
                TARGET_RGB,
                camera_for(v.scene.robot.head_camera, v.scene.workspace, []),
                v.T_world_optical,
            )
            t = time.perf_counter()
            obs = observe(
                v.points,
                v.rgb,
                v.T_world_optical[:3, 3],
                WorkspacePrior.around(v.scene.workspace, 0.08),
                0.01,
                model,
                v.scene.target.shape,
                np.random.default_rng(0),
            )
            times.append(time.perf_counter() - t)
            scene = scene_from_observation(obs, v.scene)
            ws_err.append(
                max(
                    np.abs(np.subtract(scene.workspace.min_m, v.scene.workspace.min_m)).max(),
                    np.abs(np.subtract(scene.workspace.max_m, v.scene.workspace.max_m)).max(),
                )
            )
            for r in match_objects(v.scene, scene):
                if r.true_id == "target" or r.position_m is None:
                    continue
                classes.append(r.class_right)
                (pos_cyl if r.classes == "cylinder" else pos_other).append(r.position_m)
                if r.yaw_deg is not None:
                    yaw_box.append(r.yaw_deg)
            in_view = int(np.sum(v.labels == v.names.index("target"))) > 300
            target_total += 1
            target_right += int((obs.target_pose is not None) == in_view)
        objs = [_objects_of(v) for v in views]
        for a in range(3):
            for b in range(3):
                if a == b:
                    continue
                db = [DatabaseObject(oid, (c,)) for oid, c in objs[a]]
                m = register([c for _, c in objs[b]], db)
                ok = all(
                    (db[i].id if i is not None else None) == (oid if oid in [d.id for d in db] else None)
                    for (oid, _), i in zip(objs[b], m)
                )
                pairs_total += 1
                pairs_right += int(ok)
        rng = np.random.default_rng(len(name))
        for trial in range(args.reloc_trials):
            k = [0, 2][trial % 2]
            cur = render_view(name, k, seed=100 + trial)
            cam = cur.scene.robot.head_camera
            T_wb = cur.T_world_optical @ np.linalg.inv(transform_from_xyz_rpy(cam.xyz_m, cam.rpy_deg) @ T_BODY_OPTICAL)
            scan = (cur.points - T_wb[:3, 3]) @ T_wb[:3, :3]
            truth = Pose2(T_wb[0, 3], T_wb[1, 3], math.degrees(math.atan2(T_wb[1, 0], T_wb[0, 0])))
            a, d, dyaw = rng.uniform(0, 2 * math.pi), rng.uniform(0.05, 0.1), rng.uniform(-10, 10)
            guess = Pose2(truth.x_m + d * math.cos(a), truth.y_m + d * math.sin(a), truth.yaw_deg + dyaw)
            t = time.perf_counter()
            res = Relocalizer().relocalize(views[1].points if views[1].pose != k else views[0].points, scan, guess)
            reloc_s.append(time.perf_counter() - t)
            reloc_m.append(math.hypot(res.pose.x_m - truth.x_m, res.pose.y_m - truth.y_m))
            reloc_deg.append(abs((res.pose.yaw_deg - truth.yaw_deg + 180) % 360 - 180))
        print(f"{name}: done", file=sys.stderr)

    def mm(v):
        return f"{np.median(v) * 1000:.1f} / {np.max(v) * 1000:.1f}"

    lines = [
        "| measure (9 scenes x 3 poses, noise on) | median / worst | goal |",
        "|---|---|---|",
        f"| cylinder position error, mm ({len(pos_cyl)} objects) | {mm(pos_cyl)} | < 10 |",
        f"| box / prism footprint centroid error, mm ({len(pos_other)}) | {mm(pos_other)} | < 10 |",
        f"| box yaw error, deg ({len(yaw_box)}) | {np.median(yaw_box):.1f} / {np.max(yaw_box):.1f} | < 5 |",
        f"| class right (cylinder / box / prism) | {np.mean(classes) * 100:.1f}% of {len(classes)} | 100% |",
        f"| workspace bounds error, mm | {mm(ws_err)} | < 10 |",
        f"| registration: right one-to-one mapping | {pairs_right}/{pairs_total} view pairs | >= 99% |",
        f"| target detected exactly when in view | {target_right}/{target_total} views | all |",
        f"| relocalisation error, mm (odometry 5-10 cm, up to 10 deg off; {len(reloc_m)} trials) | {mm(reloc_m)} | < "
        "10 |",
        f"| relocalisation error, deg | {np.median(reloc_deg):.2f} / {np.max(reloc_deg):.2f} | < 0.5 |",
        f"| relocalisation time, s | {np.median(reloc_s):.2f} / {np.max(reloc_s):.2f} | |",
        f"| perceive one 640x480 frame, s | {np.median(times):.3f} / {np.max(times):.3f} | < 0.5 |",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
