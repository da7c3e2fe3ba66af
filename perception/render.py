"""Meshes of a shelf scene and exact ray casting against them with open3d's RaycastingScene.

Used by the simulator to render clouds and by the tests as the independent reference for
voxel visibility. open3d types stay inside this module.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from tamp.geometry import Cylinder, Pose2, Shape, footprint_polygon
from tamp.robot_file import CameraSpec
from tamp.world import BOARD_THICKNESS_M, Workspace

CYLINDER_RESOLUTION = 256


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh as plain arrays."""

    vertices: np.ndarray
    """(n, 3) float, global frame."""
    triangles: np.ndarray
    """(m, 3) int, counter-clockwise seen from outside."""


def box_mesh(lo: Sequence[float], hi: Sequence[float]) -> Mesh:
    """An axis-aligned box."""
    m = o3d.geometry.TriangleMesh.create_box(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
    m.translate(np.asarray(lo, dtype=float))
    return Mesh(np.asarray(m.vertices).copy(), np.asarray(m.triangles).copy())


def extrusion_mesh(polygon_xy: np.ndarray, z0: float, z1: float) -> Mesh:
    """A vertical prism over a convex counter-clockwise polygon."""
    n = len(polygon_xy)
    bottom = np.column_stack([polygon_xy, np.full(n, z0)])
    top = np.column_stack([polygon_xy, np.full(n, z1)])
    vertices = np.vstack([bottom, top, [[*polygon_xy.mean(axis=0), z0]], [[*polygon_xy.mean(axis=0), z1]]])
    cb, ct = 2 * n, 2 * n + 1
    tris = []
    for i in range(n):
        j = (i + 1) % n
        tris += [[i, j, n + j], [i, n + j, n + i]]  # side
        tris += [[cb, j, i], [ct, n + i, n + j]]  # bottom (facing down), top (facing up)
    return Mesh(vertices, np.asarray(tris, dtype=np.int64))


def object_mesh(shape: Shape, pose: Pose2, floor_z_m: float) -> Mesh:
    """An object standing on the shelf floor."""
    if isinstance(shape, Cylinder):
        a = np.arange(CYLINDER_RESOLUTION) * (2 * np.pi / CYLINDER_RESOLUTION)
        # Circumscribe the circle: a polygon whose edges touch it errs outward by < 3 µm here.
        r = shape.radius_m / np.cos(np.pi / CYLINDER_RESOLUTION)
        poly = np.column_stack([pose.x_m + r * np.cos(a), pose.y_m + r * np.sin(a)])
    else:
        poly = footprint_polygon(shape, pose)
    return extrusion_mesh(poly, floor_z_m, floor_z_m + shape.height_m)


def shelf_meshes(workspace: Workspace, thickness_m: float = BOARD_THICKNESS_M) -> list[Mesh]:
    """The boards around the cell as meshes."""
    return [box_mesh(lo, hi) for lo, hi in workspace.boards(thickness_m)]


class RayCaster:
    """An open3d RaycastingScene over the shelf and objects; geometry ids in insertion order."""

    def __init__(self, meshes: Sequence[Mesh]) -> None:
        self._scene = o3d.t.geometry.RaycastingScene()
        self.ids = []
        for m in meshes:
            tm = o3d.t.geometry.TriangleMesh()
            tm.vertex.positions = o3d.core.Tensor(m.vertices.astype(np.float32))
            tm.triangle.indices = o3d.core.Tensor(m.triangles.astype(np.int32))
            self.ids.append(self._scene.add_triangles(tm))

    def cast(self, rays: np.ndarray) -> dict[str, np.ndarray]:
        """open3d's answer for rays (..., 6) = origin, direction: t_hit, geometry_ids, primitive_normals."""
        ans = self._scene.cast_rays(o3d.core.Tensor(np.asarray(rays, dtype=np.float32)))
        return {k: ans[k].numpy() for k in ("t_hit", "geometry_ids", "primitive_normals")}

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray parameter of the first hit (in units of the direction's length) and the geometry id."""
        ans = self.cast(np.hstack([origins, directions]))
        return ans["t_hit"].astype(np.float64), ans["geometry_ids"].astype(np.int64)


def scene_caster(workspace: Workspace, objects: Sequence[tuple[Shape, Pose2]]) -> RayCaster:
    """Boards first (ids 0-4), then one mesh per object in order."""
    meshes = shelf_meshes(workspace) + [object_mesh(s, p, workspace.min_m[2]) for s, p in objects]
    return RayCaster(meshes)


# -- the synthetic RGB-D sensor -------------------------------------------------------------

TARGET_RGB = (220, 30, 40)
"""The target's colour, known a priori like its geometry (thesis 1.2)."""
BOARD_RGB = (205, 175, 125)
ROOM_RGB = (150, 150, 155)
_PALETTE = (
    (40, 110, 220),
    (40, 170, 80),
    (235, 170, 30),
    (150, 60, 190),
    (30, 180, 190),
    (120, 90, 50),
    (230, 110, 170),
    (90, 90, 90),
)

T_BODY_OPTICAL = np.eye(4)
T_BODY_OPTICAL[:3, :3] = [[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]
"""Camera body frame (x forward, y left, z up) <- optical frame (z forward, x right, y down)."""


def object_rgb(index: int) -> tuple[int, int, int]:
    """The base colour of the index-th object of a scene (the target has `TARGET_RGB`)."""
    return _PALETTE[index % len(_PALETTE)]


@dataclass(frozen=True)
class SensorNoise:
    """A structured-light depth camera's errors (Kinect / Xtion-like)."""

    depth_sigma_per_m2: float = 0.0012
    """Gaussian depth noise sigma = this x depth^2, 1/m (1.0 mm at 0.9 m)."""
    disparity_baseline_m: float = 0.075
    """Projector-camera baseline for disparity quantisation, m."""
    disparity_subpixel: float = 8.0
    """Disparity steps per pixel; depth step = depth^2 / (f b subpixel), m."""
    grazing_start_deg: float = 75.0
    """Beyond this angle between ray and surface normal returns start to go missing, deg."""
    grazing_end_deg: float = 88.0
    """Beyond this angle no return, deg."""
    dropout: float = 0.002
    """Probability of a missing return anywhere."""
    colour_sigma: float = 3.0
    """Gaussian colour noise per channel, 0-255 units."""


@dataclass(frozen=True, eq=False)
class Cloud:
    """An organised RGB-D cloud in the optical frame of the camera that took it."""

    points: np.ndarray
    """(h, w, 3) float32, optical frame (x right, y down, z forward), m; NaN where no return."""
    rgb: np.ndarray
    """(h, w, 3) uint8."""
    labels: np.ndarray
    """(h, w) int32 index into `names` of the surface hit, -1 for none: ground truth, not on the wire."""
    names: tuple[str, ...] = ()
    """What each label is: "board", "room", an object id or "target"."""

    def valid(self) -> np.ndarray:
        return np.isfinite(self.points[..., 2])

    def world_points(self, T_world_optical: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Valid points in the world frame (n, 3), their colours (n, 3) uint8 and labels (n,)."""
        ok = self.valid()
        p = self.points[ok].astype(np.float64)
        return p @ T_world_optical[:3, :3].T + T_world_optical[:3, 3], self.rgb[ok], self.labels[ok]


@dataclass(frozen=True)
class RenderItem:
    """One object to render: id, shape and pose ("target" for the target)."""

    id: str
    shape: Shape
    pose: Pose2
    rgb: tuple[int, int, int]


def room_meshes(workspace: Workspace, thickness_m: float = BOARD_THICKNESS_M) -> list[Mesh]:
    """The ground, the cabinet under the cell and a wall behind it: structure for relocalisation."""
    (x0, y0, z0), (x1, y1, _) = workspace.min_m, workspace.max_m
    t = thickness_m
    return [
        box_mesh((-3.0, -3.0, -0.05), (x1 + 0.5, 3.0, 0.0)),  # ground
        box_mesh((x0, y0 - t, 0.0), (x1 + t, y1 + t, z0 - t)),  # cabinet
        box_mesh((x1 + 0.3, -3.0, 0.0), (x1 + 0.4, 3.0, 2.5)),  # wall
        box_mesh((-1.5, y1 + 0.8, 0.0), (x1 + 0.3, y1 + 0.9, 2.5)),  # side wall, left
    ]


class SyntheticCamera:
    """Renders organised XYZRGB clouds of a shelf scene from any camera pose, seeded noise."""

    def __init__(
        self,
        workspace: Workspace,
        items: Sequence[RenderItem],
        intrinsics: np.ndarray,
        width_px: int,
        height_px: int,
        min_range_m: float,
        max_range_m: float,
    ) -> None:
        self.workspace = workspace
        self.items = tuple(items)
        self.K = np.asarray(intrinsics, dtype=float)
        self.width_px, self.height_px = width_px, height_px
        self.min_range_m, self.max_range_m = min_range_m, max_range_m
        floor = workspace.min_m[2]
        boards = shelf_meshes(workspace)
        room = room_meshes(workspace)
        meshes = boards + room + [object_mesh(it.shape, it.pose, floor) for it in self.items]
        self.names = ("board", "room") + tuple(it.id for it in self.items)
        self._label_of_geometry = np.array(
            [0] * len(boards) + [1] * len(room) + list(range(2, 2 + len(self.items))) + [-1]
        )
        rgb = [BOARD_RGB, ROOM_RGB] + [it.rgb for it in self.items]
        self._rgb_of_label = np.array(rgb, dtype=float)
        self._caster = RayCaster(meshes)

    def render(
        self, T_world_optical: np.ndarray, rng: np.random.Generator | None = None, noise: SensorNoise | None = None
    ) -> Cloud:
        """One frame; `noise=None` gives exact depth (then `rng` is unused)."""
        h, w = self.height_px, self.width_px
        T_optical_world = np.linalg.inv(T_world_optical)
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(self.K), o3d.core.Tensor(T_optical_world), w, h
        )
        ans = self._caster.cast(rays.numpy())
        depth = ans["t_hit"].astype(np.float64)  # z-depth: ray directions have unit optical z
        gid = ans["geometry_ids"].astype(np.int64)
        gid = np.where(np.isfinite(depth), gid, len(self._label_of_geometry) - 1)
        labels = self._label_of_geometry[np.minimum(gid, len(self._label_of_geometry) - 1)]
        dirs = rays.numpy()[..., 3:].astype(np.float64)
        normals = ans["primitive_normals"].astype(np.float64)
        ok = np.isfinite(depth) & (depth >= self.min_range_m) & (depth <= self.max_range_m)
        base = self._rgb_of_label[np.maximum(labels, 0)]
        hit_world = T_world_optical[:3, 3] + dirs * np.where(ok, depth, 0.0)[..., None]
        # Texture: stripes over height and around the object, so colour carries pattern as well as hue.
        stripes = 0.85 + 0.15 * np.sin(hit_world[..., 2] * 2 * np.pi / 0.04 + labels * 1.3) * np.cos(
            (hit_world[..., 0] + hit_world[..., 1]) * 2 * np.pi / 0.05
        )
        colour = base * stripes[..., None]
        if noise is not None:
            rng = rng if rng is not None else np.random.default_rng(0)
            depth = depth + rng.normal(0.0, 1.0, depth.shape) * noise.depth_sigma_per_m2 * np.where(ok, depth, 0.0) ** 2
            fb = self.K[0, 0] * noise.disparity_baseline_m
            with np.errstate(divide="ignore", invalid="ignore"):
                disparity = np.round(fb / depth * noise.disparity_subpixel) / noise.disparity_subpixel
                depth = fb / disparity
            cos_angle = np.abs(np.sum(dirs * normals, axis=-1)) / np.linalg.norm(dirs, axis=-1)
            angle = np.degrees(np.arccos(np.clip(cos_angle, 0.0, 1.0)))
            p_drop = np.clip(
                (angle - noise.grazing_start_deg) / (noise.grazing_end_deg - noise.grazing_start_deg), 0.0, 1.0
            )
            p_drop = np.maximum(p_drop, noise.dropout)
            ok &= rng.random(depth.shape) >= p_drop
            colour = colour + rng.normal(0.0, noise.colour_sigma, colour.shape)
        # Along the rays actually cast (open3d's pixel convention), in the optical frame.
        dirs_optical = dirs @ T_optical_world[:3, :3].T
        points = dirs_optical * (depth / dirs_optical[..., 2])[..., None]
        points[~ok] = np.nan
        labels = np.where(ok, labels, -1).astype(np.int32)
        rgb = np.clip(np.where(ok[..., None], colour, 0.0), 0, 255).astype(np.uint8)
        return Cloud(points.astype(np.float32), rgb, labels, self.names)


def render_items(objects: Sequence[tuple[str, Shape, Pose2]], target: tuple[Shape, Pose2] | None) -> list[RenderItem]:
    """Objects in their palette colours, the target (if placed) in `TARGET_RGB`."""
    items = [RenderItem(oid, shape, pose, object_rgb(i)) for i, (oid, shape, pose) in enumerate(objects)]
    if target is not None:
        items.append(RenderItem("target", target[0], target[1], TARGET_RGB))
    return items


def T_world_optical(camera: CameraSpec, robot_pose: Pose2) -> np.ndarray:
    """The optical frame of a base-mounted camera with the robot at `robot_pose`."""
    from tamp.visibility import T_world_base, transform_from_xyz_rpy

    return T_world_base(robot_pose) @ transform_from_xyz_rpy(camera.xyz_m, camera.rpy_deg) @ T_BODY_OPTICAL


def camera_for(camera: CameraSpec, workspace: Workspace, items: Sequence[RenderItem]) -> SyntheticCamera:
    """A synthetic camera with a camera spec's intrinsics and range."""
    K = np.array([[camera.fx_px, 0.0, camera.cx_px], [0.0, camera.fy_px, camera.cy_px], [0.0, 0.0, 1.0]])
    return SyntheticCamera(
        workspace, items, K, camera.width_px, camera.height_px, camera.min_range_m, camera.max_range_m
    )
