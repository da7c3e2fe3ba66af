"""Rerun recordings of a scene, a plan and its search tree (`tamp plan --rrd PATH`, `tamp
replan --rrd PATH`), and of a whole run from its MCAP log (`tamp simulate --rrd PATH`).

The planner feeds `TreeRecorder` through its `on_expand` callback; without `--rrd` nothing
here runs. The recording holds: the shelf's boards and objects, the possible target poses
(grey hidden, green revealed by the plan, stepping along the `step` timeline), the robot pose
candidates, the head camera at the start; the search tree as a graph, one node per expansion
on the `expansion` timeline (label: action, g, h, revealed fraction), the chosen path in red;
a blueprint with the 3D view beside the tree. rerun types stay inside this module.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from tamp.geometry import Box, Cylinder, canonical_pose, footprint_polygon
from tamp.visibility import T_world_base, transform_from_xyz_rpy

MAX_TREE_NODES = 5000
"""Nodes logged at most (the first ones expanded); larger trees are cut, and the cut is logged."""


@dataclass
class TreeRecorder:
    """An `on_expand` callback that keeps what the tree view needs, nothing else."""

    nodes: list[tuple[int, int, str, float, float, int]] = field(default_factory=list)
    """(id, parent id, action, g s, h s, possible target poses revealed) in expansion order."""
    goal: int | None = None
    """The id of the goal node, when the search reached it."""

    def __call__(self, event) -> None:
        if event.goal:
            self.goal = event.node_id
        if len(self.nodes) >= MAX_TREE_NODES and not event.goal:
            return
        revealed = bin(getattr(event.node, "revealed", 0)).count("1")
        self.nodes.append((event.node_id, event.parent_id, _action_label(event.action), event.g, event.h, revealed))


def _action_label(action) -> str:
    if action is None:
        return "start"
    kind = getattr(action, "kind", type(action).__name__)
    if kind == "move":
        return f"move {action.to_pose}"
    if hasattr(action, "obj"):
        return f"{kind} {action.obj}"
    return kind


def write_plan_rrd(path: str | Path, problem, plan, tree: TreeRecorder) -> None:
    """Save a recording of the problem, the plan and the tree to `path` (no viewer needed)."""
    scene = problem.scene
    rec = rr.RecordingStream("ario-tamp", recording_id=f"plan-{scene.name}-{plan.seed}")
    rec.save(str(path))
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="scene", name="shelf"), rrb.GraphView(origin="tree", name="search tree")
            )
        )
    )
    _log_scene(rec, problem)
    _log_tree(rec, tree, problem.hidden.n)
    _log_plan(rec, problem, plan)
    rec.flush()


def _log_scene(rec: rr.RecordingStream, problem) -> None:
    scene, ws = problem.scene, problem.scene.workspace
    boards = ws.boards()
    lo, hi = np.array([b[0] for b in boards]), np.array([b[1] for b in boards])
    rec.log(
        "scene/boards",
        rr.Boxes3D(centers=(lo + hi) / 2, half_sizes=(hi - lo) / 2, colors=[205, 175, 125, 90]),
        static=True,
    )
    for k, pose in enumerate(problem.robot_poses.poses):
        T = T_world_base(pose)
        rec.log(
            f"scene/robot_poses/{k}",
            rr.Arrows3D(origins=[T[:3, 3]], vectors=[T[:3, 0] * 0.3], labels=[f"pose {k}"], colors=[60, 60, 200]),
            static=True,
        )
    cam = scene.robot.head_camera
    start = problem.robot_poses.poses[problem.robot_poses.start]
    T = T_world_base(start) @ transform_from_xyz_rpy(cam.xyz_m, cam.rpy_deg)
    # rerun's pinhole looks along +z (RDF): turn the body frame (x forward) into it.
    R = T[:3, :3] @ np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    rec.log("scene/head_camera", rr.Transform3D(translation=T[:3, 3], mat3x3=R), static=True)
    rec.log(
        "scene/head_camera",
        rr.Pinhole(
            focal_length=[cam.fx_px, cam.fy_px], width=cam.width_px, height=cam.height_px, image_plane_distance=0.3
        ),
        static=True,
    )


def _log_objects(
    rec: rr.RecordingStream, floor_z: float, objects, names, root: str = "scene/objects", colour=None
) -> None:
    for name, (shape, pose) in zip(names, objects):
        h = shape.height_m
        centre = [pose.x_m, pose.y_m, floor_z + h / 2]
        if isinstance(shape, Cylinder):
            rec.log(
                f"{root}/{name}",
                rr.Cylinders3D(lengths=[h], radii=[shape.radius_m], centers=[centre], colors=colour or [40, 110, 220]),
            )
        elif isinstance(shape, Box):
            rec.log(
                f"{root}/{name}",
                rr.Boxes3D(
                    centers=[centre],
                    half_sizes=[[shape.size_m[0] / 2, shape.size_m[1] / 2, h / 2]],
                    rotation_axis_angles=[rr.RotationAxisAngle(axis=[0, 0, 1], degrees=pose.yaw_deg)],
                    colors=colour or [235, 170, 30],
                ),
            )
        else:
            poly = footprint_polygon(shape, pose)
            ring = np.vstack([poly, poly[:1]])
            strips = [
                np.column_stack([ring, np.full(len(ring), floor_z)]),
                np.column_stack([ring, np.full(len(ring), floor_z + h)]),
            ]
            rec.log(f"{root}/{name}", rr.LineStrips3D(strips, colors=colour or [40, 170, 80]))


def _log_plan(rec: rr.RecordingStream, problem, plan) -> None:
    rec.reset_time()
    scene, ht = problem.scene, problem.hidden
    floor = scene.workspace.min_m[2]
    names = [o.id for o in scene.objects]
    centres = np.column_stack([ht.xy_m, np.full(ht.n, floor + scene.target.shape.height_m / 2)])
    objects = [(o.shape, o.pose) for o in scene.objects]
    robot = problem.robot_poses.start
    revealed = ht.revealed(problem.visibility.view(robot, objects).visible)
    for k in range(len(plan.actions) + 1):
        rec.set_time("step", sequence=k)
        if k > 0:
            a = plan.actions[k - 1]
            robot = a.robot_pose
            if a.object is not None and a.to_pose is not None and a.object in names:
                j = names.index(a.object)
                objects[j] = (objects[j][0], canonical_pose(*a.to_pose))
            # What the plan has revealed so far: every view along it, computed as the planner does.
            revealed = revealed | ht.revealed(problem.visibility.view(robot, objects).visible)
            rec.log(
                "scene/plan",
                rr.TextDocument(
                    f"step {k}: {a.type} {a.object or ''} at pose {a.robot_pose}; {a.cumulative_time_s:.0f} s; "
                    f"revealed {revealed.mean():.0%}"
                ),
            )
        _log_objects(rec, floor, objects, names)
        colours = np.where(revealed[:, None], [[60, 200, 60]], [[150, 150, 150]])
        rec.log("scene/hidden_poses", rr.Points3D(centres, radii=0.003, colors=colours))


def _log_tree(rec: rr.RecordingStream, tree: TreeRecorder, n_hidden: int) -> None:
    rec.reset_time()
    for k, (nid, parent, label, g, h, revealed) in enumerate(tree.nodes):
        frac = revealed / n_hidden if n_hidden else 1.0
        rec.set_time("expansion", sequence=k)
        rec.log(f"tree/nodes/{nid}", rr.GraphNodes([str(nid)], labels=[f"{label}\ng {g:.0f} h {h:.0f} r {frac:.0%}"]))
        if parent >= 0:
            rec.log(f"tree/edges/{nid}", rr.GraphEdges([(str(parent), str(nid))], graph_type="directed"))
    if tree.goal is not None:
        # The chosen path: from the goal back through its parents.
        parents = {nid: parent for nid, parent, *_ in tree.nodes}
        path, nid = [], tree.goal
        while nid in parents:
            path.append(nid)
            nid = parents[nid]
        rec.set_time("expansion", sequence=len(tree.nodes))
        rec.log(
            "tree/path",
            rr.GraphNodes(
                [str(n) for n in reversed(path)], colors=[[220, 30, 40]] * len(path), radii=[6.0] * len(path)
            ),
        )


def write_run_rrd(path: str | Path, log, cloud_stride: int = 4) -> None:
    """A recording of a run from its MCAP log, on the robot's `time` timeline: the head clouds in
    the world frame, the base, the world model of every view, the events and each plan."""
    from bridge.recording import cloud_arrays, view_clouds
    from perception.render import T_world_optical
    from tamp.geometry import Pose2
    from tamp.world import scene_from_dict

    configs = log.topic("/tamp/config")
    if not configs:
        raise ValueError(f"{log.path}: not a tamp run recording (no /tamp/config)")
    template = scene_from_dict(log.decode(configs[0])["scene"], f"{log.path}:/tamp/config")
    rec = rr.RecordingStream("ario-tamp", recording_id=f"run-{template.name}")
    rec.save(str(path))
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(origin="run", name="robot and shelf"),
                rrb.Vertical(
                    rrb.TextLogView(origin="events", name="events"), rrb.TextDocumentView(origin="plan", name="plan")
                ),
                column_shares=[3, 2],
            )
        )
    )
    view_msgs = log.topic("/tamp/view")
    views = [log.decode(m) for m in view_msgs]
    worlds = log.topic("/tamp/world")
    floor = template.workspace.min_m[2]
    for k, (msg, v, cloud) in enumerate(zip(view_msgs, views, view_clouds(log, views))):
        rec.set_time("time", duration=msg.log_time_ns / 1e9)
        base = Pose2(*v["base"])
        T = T_world_base(base)
        rec.log(
            "run/robot",
            rr.Arrows3D(
                origins=[T[:3, 3]], vectors=[T[:3, 0] * 0.3], labels=[f"pose {v['robot_pose']}"], colors=[60, 60, 200]
            ),
        )
        if cloud is not None:
            points, rgb = cloud_arrays(log.decode(cloud))
            points, rgb = (
                points[::cloud_stride, ::cloud_stride].reshape(-1, 3),
                rgb[::cloud_stride, ::cloud_stride].reshape(-1, 3),
            )
            ok = np.isfinite(points[:, 2])
            Tc = T_world_optical(template.robot.head_camera, base)
            rec.log("run/head_points", rr.Points3D(points[ok] @ Tc[:3, :3].T + Tc[:3, 3], colors=rgb[ok], radii=0.002))
        if k < len(worlds):
            world = scene_from_dict(log.decode(worlds[k]), f"{log.path}:/tamp/world")
            if k == 0:
                boards = world.workspace.boards()
                lo, hi = np.array([b[0] for b in boards]), np.array([b[1] for b in boards])
                rec.log(
                    "run/boards",
                    rr.Boxes3D(centers=(lo + hi) / 2, half_sizes=(hi - lo) / 2, colors=[205, 175, 125, 90]),
                    static=True,
                )
            rec.log("run/objects", rr.Clear(recursive=True))
            _log_objects(
                rec, floor, [(o.shape, o.pose) for o in world.objects], [o.id for o in world.objects], "run/objects"
            )
            if world.target.pose is not None:
                _log_objects(
                    rec,
                    floor,
                    [(world.target.shape, world.target.pose)],
                    ["target"],
                    "run/objects",
                    colour=[220, 40, 30],
                )
    for msg in log.topic("/tamp/events"):
        e = log.decode(msg)
        rec.set_time("time", duration=msg.log_time_ns / 1e9)
        rec.log("events", rr.TextLog(e["text"]))
    for msg in log.topic("/tamp/plan"):
        p = log.decode(msg)
        rec.set_time("time", duration=msg.log_time_ns / 1e9)
        steps = (
            p.get("grasp", {}).get("actions", [])
            if not p["search"]["actions"] and p.get("grasp")
            else p["search"]["actions"]
        )
        lines = [
            f"{i + 1}. {a['type']} {a.get('object', '')} at pose {a['robot_pose']} ({a['time_s']:.0f} s)"
            for i, a in enumerate(steps)
        ]
        rec.log("plan", rr.TextDocument("\n".join(lines) or "nothing to do"))
    rec.flush()
