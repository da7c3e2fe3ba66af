"""The world model over a run's views (thesis 4.4): the first view fixes the shelf cell, the
voxel grid and the robot pose candidates; every view gives the objects and the target if it is
in sight, and adds what it saw empty to the space no later plan needs to look at again. An
object an earlier view saw stays in the world model while later views cannot see where it
stands (hidden behind a nearer one): an arm planned without it would sweep through it.

The runtime and `tamp replan` both go through this class, so replaying a run's clouds with
the poses it placed them at rebuilds its world model bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from perception.fusion import ObjectPoints, fuse_views, refit, standing
from perception.render import TARGET_RGB, T_world_optical, camera_for
from perception.workspace import WorkspacePrior
from perception.world_model import Observation, observe, scene_from_observation, target_model
from tamp.footprint_distance import footprint_distance
from tamp.geometry import Pose2, Shape, canonical_pose, footprint_polygon
from tamp.problem import visibility_model
from tamp.world import RobotPoses, Scene, SceneObject, Workspace, robot_pose_candidates

DEPTH_TOLERANCE_M = 0.003
"""A voxel is seen empty when its pixel measured a surface at least this far behind its centre, m
(three times the depth noise at shelf range): a surface in front of the centre, or so close behind
it that the centre may be inside the surface's object, leaves the voxel unknown."""
SAME_POSE_M = 0.01
"""A robot within this of a candidate stands at that candidate, m."""
SAME_OBJECT_M = 0.01
"""A perceived object within this of a remembered one is that object seen again (its footprint
distance, m): the view's own estimate replaces the memory."""
SEEN_THROUGH_FRACTION = 0.5
"""A remembered object is gone when a view measured surfaces behind at least this fraction of the
points sampled inside it."""


class WorldTracker:
    """Views in, a `Scene` and the space seen empty out."""

    def __init__(self, template: Scene, seed: int, prior_margin_m: float) -> None:
        self.template = template
        self.seed = seed
        self.prior = WorkspacePrior.around(template.workspace, prior_margin_m)
        self.workspace: Workspace | None = None
        """The cell the first view found; every later view keeps its grid."""
        self.poses: RobotPoses | None = None
        """Robot pose candidates, from the first view's objects."""
        self.seen: np.ndarray | None = None
        """Voxels (nx, ny, nl) some view has seen empty."""
        self._target = None
        self.remembered: tuple[SceneObject, ...] = ()
        """What the next view keeps where it cannot see: the objects of the last view that entered
        the world model, or where the robot has since put them."""
        self._points: tuple[ObjectPoints, ...] = ()
        """What the views so far saw of the objects, as of the last view that entered the world
        model; the next view uses those of objects `remembered` where they were seen."""
        self._fresh: tuple[ObjectPoints, ...] | None = None
        """The last perceived view's, until `remember` takes them."""

    def place(self, points_optical: np.ndarray, T_world_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A cloud's valid points in the world frame, and the mask of them in the (h, w) image."""
        ok = np.isfinite(points_optical[..., 2])
        T = T_world_camera
        return points_optical[ok].astype(np.float64) @ T[:3, :3].T + T[:3, 3], ok

    def perceive(
        self, points_optical: np.ndarray, rgb: np.ndarray, T_world_camera: np.ndarray
    ) -> tuple[Observation, Scene, np.ndarray, np.ndarray]:
        """One view (`T_world_camera`: the cloud's optical frame in the world): its observation, the
        scene it gives, and its valid points in the world frame with their colours."""
        points_world, ok = self.place(points_optical, T_world_camera)
        if self._target is None:
            # The target's look from a reference view of it alone (thesis 1.2: known a priori).
            start_T = T_world_optical(self.template.robot.head_camera, Pose2(0.0, 0.0, 0.0))
            cam = camera_for(self.template.robot.head_camera, self.template.workspace, [])
            self._target = target_model(self.template.workspace, self.template.target.shape, TARGET_RGB, cam, start_T)
        obs = observe(
            points_world,
            rgb[ok].astype(float),
            T_world_camera[:3, 3],
            self.prior,
            self.template.workspace.voxel_m,
            self._target,
            self.template.target.shape,
            np.random.default_rng(self.seed),
            self.template.robot.planning.yaw_step_deg,
            workspace=self.workspace,
            cell_fallback=self.template.workspace,
        )
        if self.workspace is None:
            self.workspace = obs.workspace
        obs = self._fused(obs, points_optical, T_world_camera)
        scene = scene_from_observation(obs, self.template, name=f"{self.template.name}-run")
        scene = self._with_remembered(scene, points_optical, T_world_camera)
        if self.poses is None:
            p = self.template.robot.planning
            self.poses = robot_pose_candidates(self.workspace, scene.objects, p.n_poses, p.d_wr_m, p.side_pose_offset_m)
        return obs, scene, points_world, rgb[ok]

    def remember(self, objects: Sequence[tuple[Shape, Pose2]]) -> None:
        """The objects later views keep where they cannot see: a view's that entered the world
        model (`perceive`'s scene), or where an action put them. The next view is fitted with the
        points seen of those still where they were seen (`perception.fusion.standing`): what the
        runtime remembers last before a view is recorded with it, so a replay fits the same."""
        self.remembered = tuple(SceneObject(f"object_{k + 1}", s, p) for k, (s, p) in enumerate(objects))
        if self._fresh is not None:
            self._points, self._fresh = self._fresh, None

    def _fused(self, obs: Observation, points_optical: np.ndarray, T_world_camera: np.ndarray) -> Observation:
        """The view's objects fitted with what earlier views saw of them (`perception.fusion`)."""

        def still_there(points: np.ndarray) -> np.ndarray:
            depth, measured = self._measured(points, points_optical, T_world_camera)
            with np.errstate(invalid="ignore"):
                return ~(np.isfinite(measured) & (measured > depth + DEPTH_TOLERANCE_M))

        fit = refit(
            self.workspace.min_m[2], T_world_camera[:3, 3], self.seed, self.template.robot.planning.yaw_step_deg
        )
        earlier = standing(self._points, [(o.shape, o.pose) for o in self.remembered])
        fused = fuse_views(obs.objects, obs.target_index, earlier, still_there, fit)
        self._fresh = fused.points
        return dataclasses.replace(
            obs,
            objects=fused.objects,
            clouds=tuple(obs.clouds[k] for k in fused.from_view),
            target_index=fused.target_index,
        )

    def _with_remembered(self, scene: Scene, points_optical: np.ndarray, T_world_camera: np.ndarray) -> Scene:
        """The scene with every remembered object this view neither perceived again (no perceived
        object or target within SAME_OBJECT_M of it) nor saw through."""
        placed = [(o.shape, o.pose) for o in scene.objects]
        if scene.target.pose is not None:
            placed.append((scene.target.shape, scene.target.pose))
        kept = [
            o
            for o in self.remembered
            if all(footprint_distance(o.shape, o.pose, s, p) > SAME_OBJECT_M for s, p in placed)
            and not self._seen_through(o, points_optical, T_world_camera)
        ]
        if not kept:
            return scene
        n = len(scene.objects)
        objects = scene.objects + tuple(SceneObject(f"object_{n + k + 1}", o.shape, o.pose) for k, o in enumerate(kept))
        return dataclasses.replace(
            scene,
            objects=objects,
            description=f"{scene.description}; {len(kept)} more kept from earlier views, hidden in this one",
        )

    def _seen_through(self, obj: SceneObject, points_optical: np.ndarray, T_world_camera: np.ndarray) -> bool:
        """Whether the view measured surfaces behind most points inside the object (its footprint's
        centre and halfway to each vertex, at a quarter, half and three quarters of its height):
        the object is no longer there. Points out of the image or in front of a surface count
        as not seen through."""
        poly = footprint_polygon(obj.shape, obj.pose)
        centre = poly.mean(axis=0)
        xy = np.vstack([centre, centre + 0.5 * (poly - centre)])
        floor_z = self.workspace.min_m[2]
        z = floor_z + obj.shape.height_m * np.array([0.25, 0.5, 0.75])
        points = np.column_stack([np.tile(xy, (len(z), 1)), np.repeat(z, len(xy))])
        depth, measured = self._measured(points, points_optical, T_world_camera)
        with np.errstate(invalid="ignore"):
            behind = np.isfinite(measured) & (measured > depth + DEPTH_TOLERANCE_M)
        return bool(behind.sum() >= SEEN_THROUGH_FRACTION * len(points))

    def _measured(
        self, points_world: np.ndarray, points_optical: np.ndarray, T_world_camera: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each point's depth in the camera and the depth its pixel measured (NaN where there is
        none or the point is out of the image)."""
        cam = self.template.robot.head_camera
        T = np.linalg.inv(T_world_camera)
        p = points_world @ T[:3, :3].T + T[:3, 3]
        z = p[:, 2]
        h, w = points_optical.shape[:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            # open3d casts pixel (u, v) through its centre (u + 0.5, v + 0.5).
            u = np.floor(cam.fx_px * p[:, 0] / z + cam.cx_px).astype(int)
            v = np.floor(cam.fy_px * p[:, 1] / z + cam.cy_px).astype(int)
        inside = (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
        measured = np.full(len(z), np.nan)
        measured[inside] = points_optical[v[inside], u[inside], 2]
        return z, measured

    def forget(self) -> None:
        """Drop the space earlier views saw empty (the next `look` starts it again)."""
        self.seen = None

    def seen_through(self, x_m: float, y_m: float) -> bool:
        """Whether a view has seen empty any voxel of the column over (x, y) (clamped to the cell)."""
        if self.seen is None:
            return False
        ws = self.workspace
        ix = min(ws.shape[0] - 1, max(0, int((x_m - ws.min_m[0]) / ws.voxel_m)))
        iy = min(ws.shape[1] - 1, max(0, int((y_m - ws.min_m[1]) / ws.voxel_m)))
        return bool(self.seen[ix, iy].any())

    def look(
        self,
        scene: Scene,
        base: Pose2,
        points_optical: np.ndarray | None = None,
        T_world_camera: np.ndarray | None = None,
    ) -> np.ndarray:
        """Add what the view from `base` (where the robot really stood) saw empty; returns the
        space seen so far.

        The world model says which voxels the view saw; with the view's organised cloud, a voxel
        is counted seen only where the cloud's surface lies behind its centre: one in front of it
        or at it (something perception did not model: a sliver of the target, a fragment) leaves
        it unknown, so a target seen in part keeps its pose possible.
        """
        vis = visibility_model(scene, RobotPoses((base,), 0))
        # A target in sight occupies its space and hides what is behind it, as any object: its
        # pose must stay possible should another object hide it again.
        seen_target = [(scene.target.shape, scene.target.pose)] if scene.target.pose is not None else []
        visible = vis.view(0, [(o.shape, o.pose) for o in scene.objects] + seen_target).visible
        if points_optical is not None:
            visible = visible & ~self._occluded(visible, points_optical, T_world_camera)
        self.seen = visible if self.seen is None else self.seen | visible
        return self.seen

    def _occluded(self, visible: np.ndarray, points_optical: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
        """Voxels among `visible` whose pixel measured a surface in front of, or within
        DEPTH_TOLERANCE_M behind, the voxel's centre."""
        ws = self.workspace
        i, j, k = np.nonzero(visible)
        centres = np.column_stack([ws.centres(0)[i], ws.centres(1)[j], ws.centres(2)[k]])
        z, measured = self._measured(centres, points_optical, T_world_camera)
        out = np.zeros_like(visible)
        with np.errstate(invalid="ignore"):
            hit = np.isfinite(measured) & (measured < z + DEPTH_TOLERANCE_M)
        out[i[hit], j[hit], k[hit]] = True
        return out

    def pose_index(self, pose: Pose2) -> int:
        """The candidate the robot stands at (within SAME_POSE_M; turning in place is free to
        the planner's views), appending `pose` as one when it stands at none (a log from
        another system need not stop at our candidates)."""
        for i, p in enumerate(self.poses.poses):
            if math.hypot(p.x_m - pose.x_m, p.y_m - pose.y_m) <= SAME_POSE_M:
                return i
        self.poses = RobotPoses(
            self.poses.poses + (canonical_pose(pose.x_m, pose.y_m, pose.yaw_deg),), self.poses.start
        )
        return len(self.poses.poses) - 1
