"""One head cloud to the planner's world model: workspace (3.1), objects (3.2, 3.3), and
whether the target is among them (4.4.1). The orchestration of the perception modules;
the result is the same `Scene` the planner takes from a file."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from perception.objects import PerceivedObject, perceive_objects
from perception.registration import DatabaseObject, ObjectCloud, describe, register
from perception.render import RenderItem, SyntheticCamera
from perception.target_fit import target_pose
from perception.workspace import WorkspacePrior, estimate_cell
from tamp.errors import PerceptionError, SceneError
from tamp.footprint_distance import footprint_distance
from tamp.geometry import Pose2, Shape, canonical_pose, footprint_polygon
from tamp.world import Scene, SceneObject, Target, Workspace, fits_inside, scene_from_dict, scene_to_dict

MAX_SHIFT_M = 0.015
"""A perceived footprint sticking out of the cell by less than this is moved inside, m."""
TARGET_MAX_COST = 0.6
"""D_F (4.17) below which an observation is the target: midway between the target's clusters
(0.17-0.47, the worst a target seen in part behind another object) and every other object's
(0.78 and more), over 3 views of random draws 0-29 (seed 0) and of the nine shipped scenes, noise
on. At 0.4 random draw 3's target, seen in part behind a bottle (0.44), became an obstacle that
erased its own pose from the possible ones."""


@dataclass(frozen=True, eq=False)
class Observation:
    """What one view shows: the cell, its objects with their descriptors, and the target if seen."""

    workspace: Workspace
    objects: tuple[PerceivedObject, ...]
    clouds: tuple[ObjectCloud, ...]
    target_index: int | None
    """Which of `objects` registered to the target model, if any."""
    target_pose: Pose2 | None
    cell_from_prior: tuple[str, ...] = ()
    """Bounds of the cell this view could not see, taken from the scene file's (first view only)."""


def target_model(
    workspace: Workspace,
    shape: Shape,
    rgb: tuple[int, int, int],
    camera: SyntheticCamera | None,
    T_world_optical: np.ndarray,
) -> DatabaseObject:
    """The target's database entry (4.18): a reference view of it alone at the cell's centre.

    The target's geometry and look are known a priori (thesis 1.2); `camera` supplies the
    intrinsics, its scene content is replaced. A cell whose floor the camera cannot see (far
    below or above it) has the reference view taken with the cell moved up or down until the
    target stands centred on the optical axis.
    """
    assert camera is not None
    pts, col = _alone(workspace, shape, rgb, camera, T_world_optical)
    if len(pts) < 50:
        c = T_world_optical[:3, 3]
        axis = T_world_optical[:3, 2]  # the optical frame's z: where the camera looks
        ahead_m = (workspace.min_m[0] + workspace.max_m[0]) / 2 - c[0]
        floor_z_m = c[2] + axis[2] / max(float(np.hypot(axis[0], axis[1])), 1e-9) * ahead_m - shape.height_m / 2
        dz = floor_z_m - workspace.min_m[2]
        moved = Workspace(
            (workspace.min_m[0], workspace.min_m[1], floor_z_m),
            (workspace.max_m[0], workspace.max_m[1], workspace.max_m[2] + dz),
            workspace.voxel_m,
        )
        pts, col = _alone(moved, shape, rgb, camera, T_world_optical)
    if len(pts) < 50:
        raise PerceptionError("target model: the target is not in view from the reference pose")
    return DatabaseObject("target", (describe(pts, col, T_world_optical[:3, 3]),))


def _alone(
    workspace: Workspace, shape: Shape, rgb: tuple[int, int, int], camera: SyntheticCamera, T_world_optical: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The target's points and colours seen alone at the centre of the cell `workspace`."""
    centre = Pose2((workspace.min_m[0] + workspace.max_m[0]) / 2, (workspace.min_m[1] + workspace.max_m[1]) / 2, 0.0)
    alone = SyntheticCamera(
        workspace,
        [RenderItem("target", shape, centre, rgb)],
        camera.K,
        camera.width_px,
        camera.height_px,
        camera.min_range_m,
        camera.max_range_m,
    )
    cloud = alone.render(T_world_optical)
    pts, col, lab = cloud.world_points(T_world_optical)
    mine = lab == alone.names.index("target")
    return pts[mine], col[mine]


def observe(
    points_world: np.ndarray,
    rgb: np.ndarray,
    camera_centre: np.ndarray,
    prior: WorkspacePrior,
    voxel_m: float,
    target: DatabaseObject,
    target_shape: Shape,
    rng: np.random.Generator,
    yaw_step_deg: float = 5.0,
    workspace: Workspace | None = None,
    cell_fallback: Workspace | None = None,
) -> Observation:
    """Perceive one view; `points_world` are its valid points in the world frame. With a known
    `workspace` (a run's first view found it) the cell is not detected again; with a
    `cell_fallback` (the scene file's cell) a board out of view takes its bound from it."""
    from_prior: tuple[str, ...] = ()
    if workspace is None:
        cell = estimate_cell(points_world, camera_centre, prior, voxel_m, cell_fallback)
        ws, from_prior = snap_workspace(cell.workspace), cell.from_prior
    else:
        ws = workspace
    objects = perceive_objects(points_world, rgb, ws, camera_centre, rng, yaw_step_deg)
    clouds = tuple(describe(o.points, o.rgb, camera_centre) for o in objects)
    # Only the target's look is known, not where it is: no position cue (lambda = 0).
    mapping = register(list(clouds), [target], max_cost=TARGET_MAX_COST, position_weight=0.0)
    hits = [i for i, m in enumerate(mapping) if m == 0]
    index = hits[0] if hits else None
    pose = None
    if index is not None:
        obj = objects[index]
        pose = target_pose(obj.points, target_shape, camera_centre, obj.pose, ws.min_m[2], points_world)
    return Observation(ws, tuple(objects), clouds, index, pose, from_prior)


def snap_workspace(ws: Workspace) -> Workspace:
    """Keep the detected minimum, round each extent to whole voxels (the scene rule)."""
    hi = tuple(round(lo + round((h - lo) / ws.voxel_m) * ws.voxel_m, 4) for lo, h in zip(ws.min_m, ws.max_m))
    return Workspace(ws.min_m, hi, ws.voxel_m)  # type: ignore[arg-type]


def scene_from_observation(observation: Observation, template: Scene, name: str | None = None) -> Scene:
    """The observed world as a `Scene` with the template's robot and target shape; the target's
    pose is set only when it was seen. Objects are named `object_1`... in the order perceived."""
    objects: list[SceneObject] = []
    ws = observation.workspace
    target_pose = (
        None if observation.target_pose is None else _inside(ws, template.target.shape, observation.target_pose)
    )
    placed = [] if target_pose is None else [(template.target.shape, target_pose)]
    for i, obj in enumerate(observation.objects):
        if i == observation.target_index:
            continue
        # A cluster that breaks the scene rules (a board fragment from a misplaced view, an
        # object overlapping another or the target) is left out rather than failing the whole
        # world model.
        pose = _inside(ws, obj.shape, obj.pose)
        if pose is None or any(footprint_distance(s, p, obj.shape, pose) <= 0.0 for s, p in placed):
            continue
        objects.append(SceneObject(f"object_{len(objects) + 1}", obj.shape, pose))
        placed.append((obj.shape, pose))
    scene = replace(
        template,
        name=name or template.name,
        description=f"perceived from one view: {len(objects)} objects"
        + (", target seen" if observation.target_pose else ""),
        workspace=observation.workspace,
        objects=tuple(objects),
        target=Target(template.target.shape, target_pose),
        placement=None,
    )
    try:
        # Through the loader's rules, so a perceived scene is as valid as a file.
        return scene_from_dict(scene_to_dict(scene), template.source or "perceived", robot=template.robot)
    except SceneError as exc:
        raise PerceptionError(f"the perceived scene breaks a scene rule: {exc.field}: {exc.rule}") from None


def _inside(ws: Workspace, shape: Shape, pose: Pose2, max_shift_m: float = MAX_SHIFT_M) -> Pose2 | None:
    """The pose moved just inside the cell when its footprint sticks out by sensor noise (up to
    `max_shift_m`); None when it sticks out further (a fragment, not an object)."""
    if fits_inside(ws, shape, pose) is None:
        return pose
    poly = footprint_polygon(shape, pose)
    margin = 1e-4
    dx = max(0.0, ws.min_m[0] + margin - poly[:, 0].min()) - max(0.0, poly[:, 0].max() - ws.max_m[0] + margin)
    dy = max(0.0, ws.min_m[1] + margin - poly[:, 1].min()) - max(0.0, poly[:, 1].max() - ws.max_m[1] + margin)
    if max(abs(dx), abs(dy)) > max_shift_m:
        return None
    moved = canonical_pose(pose.x_m + dx, pose.y_m + dy, pose.yaw_deg)
    return moved if fits_inside(ws, shape, moved) is None else None


def angle_error_deg(a_deg: float, b_deg: float, period_deg: float) -> float:
    """Smallest difference of two angles modulo a symmetry period."""
    if period_deg <= 0:
        return 0.0
    d = (a_deg - b_deg) % period_deg
    return min(d, period_deg - d) if not math.isclose(period_deg, 360.0) else min(d, 360.0 - d)
