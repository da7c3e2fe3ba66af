"""Camera model and voxel visibility: occupied, seen-empty or unknown (thesis 4.2.2).

A voxel is seen when the segment from the camera centre to the voxel's centre lies in the
camera's field of view and range, enters the shelf cell through its open front (so it
crosses no board), and crosses no object. Objects are vertical extrusions standing on the
floor, so a segment-object test is a 2D clip of the segment against the footprint
intersected with the parameter interval of the object's height: exact, and vectorised over
all voxels at once. Each object's shadow is computed once per (robot pose, shape, pose) and
cached; a view of a configuration is then a few boolean array operations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tamp.cache import BoundedCache
from tamp.geometry import (
    Cylinder,
    Pose2,
    Shape,
    footprint_polygon,
    footprint_reach_m,
    grid_footprint_mask,
    placement_key,
)
from tamp.robot_file import CameraSpec
from tamp.world import Workspace

try:  # the compiled shadow kernel (setup.py); the numpy version below gives the same bits
    from tamp import _geometry_kernels as _compiled
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled = None

_NO_EDGES = np.zeros((0, 3))
"""A disc's edge lines for the compiled shadow kernel: none."""


@dataclass(frozen=True)
class PinholeCamera:
    """Pinhole intrinsics and range of a depth camera; the body frame is x forward, y left, z up."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float
    min_range_m: float
    max_range_m: float

    @classmethod
    def from_spec(cls, spec: CameraSpec) -> PinholeCamera:
        return cls(
            spec.width_px,
            spec.height_px,
            spec.fx_px,
            spec.fy_px,
            spec.cx_px,
            spec.cy_px,
            spec.min_range_m,
            spec.max_range_m,
        )

    def intrinsic_matrix(self) -> np.ndarray:
        """K of the optical frame (z forward, x right, y down)."""
        return np.array([[self.fx_px, 0, self.cx_px], [0, self.fy_px, self.cy_px], [0, 0, 1.0]])

    def project(self, p_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel (u, v) and depth of body-frame points (..., 3)."""
        depth = p_camera[..., 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = self.cx_px - self.fx_px * p_camera[..., 1] / depth
            v = self.cy_px - self.fy_px * p_camera[..., 2] / depth
        return u, v, depth

    def in_view(self, p_camera: np.ndarray) -> np.ndarray:
        """Points inside the image and the depth range (pixel centres at integer coordinates)."""
        u, v, depth = self.project(p_camera)
        return (
            (depth >= self.min_range_m)
            & (depth <= self.max_range_m)
            & (u >= -0.5)
            & (u < self.width_px - 0.5)
            & (v >= -0.5)
            & (v < self.height_px - 0.5)
        )


# Body frame (x forward, y left, z up) to the optical frame (z forward, x right, y down).
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def transform_from_xyz_rpy(xyz: Sequence[float], rpy_deg: Sequence[float]) -> np.ndarray:
    """A 4x4 transform from a translation and roll-pitch-yaw (URDF convention, Rz Ry Rx)."""
    r, p, y = (math.radians(a) for a in rpy_deg)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    rot = np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    T = np.eye(4)
    T[:3, :3] = rot
    T[:3, 3] = xyz
    return T


def T_world_base(robot_pose: Pose2) -> np.ndarray:
    """The base frame of a robot standing at `robot_pose` on the floor."""
    return transform_from_xyz_rpy((robot_pose.x_m, robot_pose.y_m, 0.0), (0.0, 0.0, robot_pose.yaw_deg))


@dataclass(frozen=True, eq=False)
class View:
    """What one observation knows about the voxels of the evaluated layers."""

    visible: np.ndarray
    """(nx, ny, nl) bool: seen and empty."""
    occupied: np.ndarray
    """(nx, ny, nl) bool: inside an object."""

    @property
    def unknown(self) -> np.ndarray:
        return ~self.visible & ~self.occupied


class VisibilityModel:
    """Voxel visibility for the robot pose candidates over the lowest `n_layers` voxel layers.

    The planner only needs the layers below the target's height (DESIGN.md, 2.5D), so it
    builds the model with that many layers; tests build it for the whole grid.
    """

    def __init__(
        self,
        workspace: Workspace,
        camera: PinholeCamera,
        T_base_camera: np.ndarray,
        robot_poses: Sequence[Pose2],
        n_layers: int | None = None,
        cache_entries: int = 8192,
    ) -> None:
        self.workspace = workspace
        self.camera = camera
        nx, ny, nz = workspace.shape
        self.n_layers = nz if n_layers is None else max(1, min(nz, n_layers))
        self.grid_shape = (nx, ny, self.n_layers)
        x, y, z = workspace.centres(0), workspace.centres(1), workspace.centres(2)[: self.n_layers]
        X, Y, Z = np.meshgrid(x, y, z, indexing="ij")
        self._points = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
        self._cells = workspace.cell_xy()
        self.robot_poses = tuple(robot_poses)
        self.T_world_camera = tuple(T_world_base(p) @ T_base_camera for p in self.robot_poses)
        self._static = tuple(self._static_visible(T) for T in self.T_world_camera)
        self._shadows = BoundedCache(cache_entries)
        self._polars: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._camera_floats: dict[int, tuple[float, float, float]] = {}
        nx, ny, nl = self.grid_shape
        # C-contiguous per floor cell, for the compiled kernel: the centre's xy, each layer's z
        self._cell_xy_flat = np.ascontiguousarray(self._points.reshape(nx * ny, nl, 3)[:, 0, :2])
        self._layer_z_flat = np.ascontiguousarray(self._points.reshape(nx * ny, nl, 3)[:, :, 2])
        self._occupancy = BoundedCache(cache_entries)
        self.shadow_computations = 0

    # -- public ------------------------------------------------------------------------------

    def camera_centre(self, robot_pose: int) -> np.ndarray:
        return self.T_world_camera[robot_pose][:3, 3].copy()

    def static_visible(self, robot_pose: int) -> np.ndarray:
        """Voxels in view and range and not behind a board, with no objects."""
        return self._static[robot_pose]

    def occupancy(self, shape: Shape, pose: Pose2) -> np.ndarray:
        """(nx, ny, nl) voxels whose centre lies inside the object."""
        key = (shape, placement_key(shape, pose))
        hit = self._occupancy.get(key)
        if hit is not None:
            self._occupancy.move_to_end(key)
            return hit
        nl = self.workspace.layers_below(shape.height_m)
        cols = self.columns(shape, pose)
        occ = np.zeros(self.grid_shape, dtype=bool)
        occ[:, :, : min(nl, self.n_layers)] = cols[:, :, None]
        occ.setflags(write=False)
        self._occupancy.put(key, occ)
        return occ

    def columns(self, shape: Shape, pose: Pose2) -> np.ndarray:
        """(nx, ny) floor cells whose centre lies inside the footprint (`occupancy`'s columns)."""
        return grid_footprint_mask(shape, pose, self._cells)

    def shadow(self, robot_pose: int, shape: Shape, pose: Pose2) -> np.ndarray:
        """(nx, ny, nl) voxels whose segment to the camera crosses this object before the voxel."""
        key = (robot_pose, shape, placement_key(shape, pose))
        hit = self._shadows.get(key)
        if hit is not None:
            self._shadows.move_to_end(key)
            return hit
        self.shadow_computations += 1
        sh = self._shadow_of(robot_pose, shape, pose)
        sh.setflags(write=False)
        self._shadows.put(key, sh)
        return sh

    def shadow_layers(self, robot_pose: int, shape: Shape, pose: Pose2, layers: slice) -> np.ndarray:
        """`shadow(...)[:, :, layers]`, the same bits, computed for those layers alone: the search
        asks only about the reveal band, a few of the grid's layers."""
        key = (robot_pose, shape, placement_key(shape, pose), layers.start, layers.stop)
        hit = self._shadows.get(key)
        if hit is not None:
            self._shadows.move_to_end(key)
            return hit
        full = self._shadows.get(key[:3])
        if full is not None:
            return full[:, :, layers]
        self.shadow_computations += 1
        sh = self._shadow_of(robot_pose, shape, pose, layers)
        sh.setflags(write=False)
        self._shadows.put(key, sh)
        return sh

    def view(self, robot_pose: int, objects: Sequence[tuple[Shape, Pose2]]) -> View:
        """Seen and occupied voxels from one robot pose with these objects in the shelf."""
        occupied = np.zeros(self.grid_shape, dtype=bool)
        blocked = np.zeros(self.grid_shape, dtype=bool)
        for shape, pose in objects:
            occupied |= self.occupancy(shape, pose)
            blocked |= self.shadow(robot_pose, shape, pose)
        visible = self._static[robot_pose] & ~blocked & ~occupied
        return View(visible, occupied)

    def object_seen(self, robot_pose: int, objects: Sequence[tuple[Shape, Pose2]], index: int) -> bool:
        """Whether the camera sees some point of object `index`'s surface past the others.

        A surface point is seen when its segment is in view, enters through the front, crosses
        no other object and does not pass through the object's own interior (tested against
        the object shrunk by a millimetre, exact for convex extrusions).
        """
        shape, pose = objects[index]
        pts = surface_points(shape, pose, self.workspace.min_m[2], self.workspace.voxel_m)
        centre = self.camera_centre(robot_pose)
        T = self.T_world_camera[robot_pose]
        seen = self.camera.in_view((pts - centre) @ T[:3, :3]) & enters_through_front(centre, pts, self.workspace)
        seen &= ~segment_hits_object(centre, pts, shape, pose, self.workspace.min_m[2], margin_m=-1e-3)
        for j, (s, p) in enumerate(objects):
            if j != index and seen.any():
                seen &= ~segment_hits_object(centre, pts, s, p, self.workspace.min_m[2])
        return bool(seen.any())

    def clear_cache(self) -> None:
        """Forget every cached shadow and occupancy (benchmarks use it to time cold views)."""
        self._shadows.clear()
        self._occupancy.clear()

    # -- internals ---------------------------------------------------------------------------

    def _shadow_of(self, robot_pose: int, shape: Shape, pose: Pose2, layers: slice = slice(None)) -> np.ndarray:
        """The object's shadow over the grid's `layers`, (nx, ny, layers), from the compiled kernel
        or numpy (the same bits)."""
        nx, ny, nl = self.grid_shape
        start, stop, step = layers.indices(nl)
        if _compiled is None or step != 1:
            centre = self.camera_centre(robot_pose)
            return self._shadow_grid(centre, shape, pose, self._wedge(robot_pose, shape, pose), layers)
        out = np.empty((nx * ny, max(0, stop - start)), dtype=bool)
        angle, dist, _ = self._polar(robot_pose)
        cx, cy, cz = self._camera_xyz(robot_pose)
        bounds = self._wedge_bounds(robot_pose, shape, pose)
        disc = (pose.x_m, pose.y_m, shape.radius_m) if isinstance(shape, Cylinder) else None
        edges = _NO_EDGES if disc else np.array(_edge_lines(footprint_polygon(shape, pose), cx, cy, 0.0), dtype=float)
        floor = self.workspace.min_m[2]
        _compiled.shadow_cells(
            self._cell_xy_flat,
            self._layer_z_flat,
            start,
            (cx, cy, cz),
            disc,
            edges,
            floor,
            floor + shape.height_m,
            None if bounds is None else (angle, dist) + bounds,
            out,
        )
        return out.reshape(nx, ny, -1)

    def _wedge(self, robot_pose: int, shape: Shape, pose: Pose2) -> np.ndarray:
        """Flat indices of the floor cells an object could shadow from a robot pose: within the
        angle it subtends at the camera (plus a margin far above rounding) and not nearer to the
        camera than the object; every other cell's segment misses its footprint."""
        angle, dist, _ = self._polar(robot_pose)
        bounds = self._wedge_bounds(robot_pose, shape, pose)
        if bounds is None:
            return np.arange(len(angle))  # the camera over the object: no wedge to bound it
        towards, half, nearest = bounds
        off = np.abs((angle - towards + math.pi) % (2 * math.pi) - math.pi)
        return np.nonzero((off <= half) & (dist >= nearest))[0]

    def _wedge_bounds(self, robot_pose: int, shape: Shape, pose: Pose2) -> tuple[float, float, float] | None:
        """`_wedge` as (bearing of the object, half its angle, least distance), None when the
        camera is over the object."""
        cx, cy, _ = self._camera_xyz(robot_pose)
        dx, dy = pose.x_m - cx, pose.y_m - cy
        d = math.hypot(dx, dy)
        reach = shape.radius_m if isinstance(shape, Cylinder) else footprint_reach_m(shape)
        if d <= reach + 1e-6:
            return None
        return float(math.atan2(dy, dx)), math.asin(reach / d) + 1e-6, float(d - reach - 1e-6)

    def _camera_xyz(self, robot_pose: int) -> tuple[float, float, float]:
        """`camera_centre` as plain floats."""
        hit = self._camera_floats.get(robot_pose)
        if hit is None:
            hit = self._camera_floats[robot_pose] = tuple(float(v) for v in self.camera_centre(robot_pose))
        return hit

    def _polar(self, robot_pose: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Bearing and distance of every floor cell's centre from the camera (xy), per robot pose."""
        hit = self._polars.get(robot_pose)
        if hit is None:
            centre = self.camera_centre(robot_pose)[:2]
            nx, ny, nl = self.grid_shape
            cells = self._points.reshape(nx * ny, nl, 3)[:, 0, :2]
            d = cells - centre
            hit = self._polars[robot_pose] = (np.arctan2(d[:, 1], d[:, 0]), np.hypot(d[:, 0], d[:, 1]), centre)
        return hit

    def _shadow_grid(
        self,
        centre: np.ndarray,
        shape: Shape,
        pose: Pose2,
        wedge: np.ndarray | None = None,
        layers: slice = slice(None),
    ) -> np.ndarray:
        # Every layer of a floor cell shares the segment's xy projection, so clip it against the
        # footprint once per cell, then intersect with each layer's height interval. `wedge`
        # (flat cell indices) bounds the cells the footprint can shadow at all.
        nx, ny, nl = self.grid_shape
        cells = self._points.reshape(nx * ny, nl, 3)[:, 0, :2]
        sub = np.arange(nx * ny) if wedge is None else wedge
        lo_xy, hi_xy = footprint_interval(centre[:2], cells[sub], shape, pose)
        # Only cells whose segment meets the footprint before the cell can be shadowed.
        keep = (np.minimum(hi_xy, 1.0) - np.maximum(lo_xy, 0.0) > 1e-9) & (lo_xy < 1.0 - 1e-9)
        candidates, lo_xy, hi_xy = sub[keep], lo_xy[keep], hi_xy[keep]
        n_layers = len(range(nl)[layers])
        out = np.zeros((nx * ny, n_layers), dtype=bool)
        if len(candidates):
            pz = self._points.reshape(nx * ny, nl, 3)[candidates, layers, 2]
            floor = self.workspace.min_m[2]
            z_lo, z_hi = height_interval(centre[2], pz, floor, floor + shape.height_m)
            out[candidates] = _hit(np.maximum(lo_xy[:, None], z_lo), np.minimum(hi_xy[:, None], z_hi))
        return out.reshape(nx, ny, n_layers)

    def _static_visible(self, T_world_camera: np.ndarray) -> np.ndarray:
        centre = T_world_camera[:3, 3]
        p_camera = (self._points - centre) @ T_world_camera[:3, :3]
        in_view = self.camera.in_view(p_camera)
        through_front = enters_through_front(centre, self._points, self.workspace)
        return (in_view & through_front).reshape(self.grid_shape)


def surface_points(shape: Shape, pose: Pose2, floor_z_m: float, spacing_m: float) -> np.ndarray:
    """Points on the side and top of an upright extrusion, about `spacing_m` apart."""
    poly = footprint_polygon(shape, pose)
    ring = []
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        k = max(1, int(math.ceil(np.linalg.norm(b - a) / spacing_m)))
        ring.append(a + (b - a) * (np.arange(k)[:, None] / k))
    ring_xy = np.concatenate(ring)
    heights = floor_z_m + np.linspace(0.0, shape.height_m, max(2, int(math.ceil(shape.height_m / spacing_m)) + 1))
    side = np.concatenate([np.column_stack([ring_xy, np.full(len(ring_xy), z)]) for z in heights])
    centre = np.array([pose.x_m, pose.y_m])
    top = np.concatenate([centre + (ring_xy - centre) * f for f in (0.0, 0.5)])
    top = np.column_stack([top, np.full(len(top), floor_z_m + shape.height_m)])
    return np.concatenate([side, top])


def enters_through_front(centre: np.ndarray, points: np.ndarray, workspace: Workspace) -> np.ndarray:
    """Segments from `centre` (outside the cell) to `points` (inside) that enter through the open front.

    The boards cover every other face of the cell, so a segment entering through any other
    face has crossed a board; one entering through the front face crossed nothing of the shelf.
    """
    d = points - centre
    lo, hi = np.asarray(workspace.min_m), np.asarray(workspace.max_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_lo = (lo - centre) / d
        t_hi = (hi - centre) / d
    enter = np.where(d != 0, np.minimum(t_lo, t_hi), -np.inf)
    if centre[0] >= lo[0]:
        # The camera is inside the cell's depth range: nothing blocks the front.
        return np.ones(len(points), dtype=bool)
    return (enter[:, 0] >= enter[:, 1]) & (enter[:, 0] >= enter[:, 2])


def segment_hits_object(
    centre: np.ndarray,
    points: np.ndarray,
    shape: Shape,
    pose: Pose2,
    floor_z_m: float,
    margin_m: float = 0.0,
) -> np.ndarray:
    """Segments from `centre` to each of `points` that cross the object strictly before the point."""
    lo, hi = footprint_interval(centre[:2], points[:, :2], shape, pose, margin_m)
    z_lo, z_hi = height_interval(centre[2], points[:, 2], floor_z_m, floor_z_m + shape.height_m + margin_m)
    return _hit(np.maximum(lo, z_lo), np.minimum(hi, z_hi))


def _hit(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    # Strictly before the point; a graze of zero length is no hit.
    lo = np.maximum(lo, 0.0)
    hi = np.minimum(hi, 1.0)
    return (hi - lo > 1e-9) & (lo < 1.0 - 1e-9)


def height_interval(cz: float, pz: np.ndarray, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """Parameters s of z(s) = cz + s (pz - cz) within [z0, z1]."""
    dz = pz - cz
    with np.errstate(divide="ignore", invalid="ignore"):
        s_a = (z0 - cz) / dz
        s_b = (z1 - cz) / dz
    flat = dz == 0
    inside = z0 <= cz <= z1
    lo = np.where(flat, -np.inf if inside else np.inf, np.minimum(s_a, s_b))
    hi = np.where(flat, np.inf if inside else -np.inf, np.maximum(s_a, s_b))
    return lo, hi


def footprint_interval(
    centre_xy: np.ndarray, points_xy: np.ndarray, shape: Shape, pose: Pose2, margin_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Parameters s where the 2D segment centre -> point lies inside the footprint (empty: lo >= hi).

    Products are summed one by one, never by `@`: a matrix product's rounding depends on the BLAS
    kernel the machine picks (fused multiply-adds or not), and the shadows, hence the plans, must
    not; the compiled shadow kernel makes the same operations."""
    cx, cy = float(centre_xy[0]), float(centre_xy[1])
    dx, dy = points_xy[:, 0] - cx, points_xy[:, 1] - cy
    n = len(points_xy)
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if isinstance(shape, Cylinder):
        ax, ay = cx - pose.x_m, cy - pose.y_m
        r = shape.radius_m + margin_m
        qa = dx * dx + dy * dy
        qb = (2.0 * dx) * ax + (2.0 * dy) * ay
        qc = (ax * ax + ay * ay) - r * r
        disc = qb * qb - (4.0 * qa) * qc
        ok = (disc >= 0) & (qa > 0)
        root = np.sqrt(np.where(ok, disc, 0.0))
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = np.where(ok, (-qb - root) / (2 * qa), np.inf)
            hi = np.where(ok, (-qb + root) / (2 * qa), -np.inf)
        vertical = qa == 0
        if np.any(vertical):
            inside = qc <= 0
            lo = np.where(vertical, -np.inf if inside else np.inf, lo)
            hi = np.where(vertical, np.inf if inside else -np.inf, hi)
        return lo, hi
    for nx, ny, q in _edge_lines(footprint_polygon(shape, pose), cx, cy, margin_m):
        nd = dx * nx + dy * ny
        with np.errstate(divide="ignore", invalid="ignore"):
            s = q / nd
        lo = np.where(nd < 0, np.maximum(lo, s), lo)
        hi = np.where(nd > 0, np.minimum(hi, s), hi)
        if q < 0:
            hi = np.where(nd == 0, -np.inf, hi)
    return lo, hi


def _edge_lines(poly: np.ndarray, cx: float, cy: float, margin_m: float) -> list[tuple[float, float, float]]:
    """Per edge of a counter-clockwise polygon: its outward unit normal and the offset q of its
    line (grown by `margin_m`) from the point (cx, cy) along it, as plain floats."""
    pts = poly.tolist()
    m = len(pts)
    out = []
    for i in range(m):
        (ax, ay), (bx, by) = pts[i], pts[(i + 1) % m]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        nx, ny = ey / length, -ex / length
        out.append((nx, ny, (nx * (ax - cx) + ny * (ay - cy)) + margin_m))
    return out
