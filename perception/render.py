"""Meshes of a shelf scene and exact ray casting against them with open3d's RaycastingScene.

Used by the simulator to render clouds and by the tests as the independent reference for
voxel visibility. open3d types stay inside this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import open3d as o3d

from tamp.geometry import Cylinder, Pose2, Shape, footprint_polygon
from tamp.world import Workspace

BOARD_THICKNESS_M = 0.02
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
    """The boards around the cell: floor, top, left, right and back; the front is open."""
    (x0, y0, z0), (x1, y1, z1) = workspace.min_m, workspace.max_m
    t = thickness_m
    return [
        box_mesh((x0, y0 - t, z0 - t), (x1 + t, y1 + t, z0)),  # floor
        box_mesh((x0, y0 - t, z1), (x1 + t, y1 + t, z1 + t)),  # top
        box_mesh((x0, y1, z0 - t), (x1 + t, y1 + t, z1 + t)),  # left
        box_mesh((x0, y0 - t, z0 - t), (x1 + t, y0, z1 + t)),  # right
        box_mesh((x1, y0 - t, z0 - t), (x1 + t, y1 + t, z1 + t)),  # back
    ]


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

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ray parameter of the first hit (in units of the direction's length) and the geometry id."""
        rays = np.hstack([origins, directions]).astype(np.float32)
        ans = self._scene.cast_rays(o3d.core.Tensor(rays))
        return ans["t_hit"].numpy().astype(np.float64), ans["geometry_ids"].numpy().astype(np.int64)


def scene_caster(workspace: Workspace, objects: Sequence[tuple[Shape, Pose2]]) -> RayCaster:
    """Boards first (ids 0-4), then one mesh per object in order."""
    meshes = shelf_meshes(workspace) + [object_mesh(s, p, workspace.min_m[2]) for s, p in objects]
    return RayCaster(meshes)
