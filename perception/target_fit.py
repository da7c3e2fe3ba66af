"""The target's pose from its points and its known shape (thesis 1.2: the target's geometry is
known a priori). A partly hidden target shows a sliver of itself; fitted as an unknown object its
footprint is the sliver's, centimetres from where it stands. Fitted with its known size, the
sliver fixes where the box or cylinder is, and the rest of the view says where it cannot be."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tamp.geometry import Box, Cylinder, Pose2, Shape, canonical_pose, footprint_contains, footprint_polygon
from tamp.world import Scene

SIDE_BELOW_TOP_M = 0.01
"""Points this far below the target's top are on its sides, m."""
INSIDE_TOLERANCE_M = 0.003
"""A box pose may leave the target's points outside its footprint by this much (sensor noise), m."""
SEEN_THROUGH_SHRINK_M = 0.004
"""A ray of the view passing through the box shrunk by this much (sensor noise) says the box is not there, m."""
TIE_M2 = 1e-6
"""Box poses whose cost is within this of the best fit alike, m^2 (a face 1 mm off)."""
POSITION_STEP_M = 0.001
COARSE_YAW_STEP_DEG = 5.0
FINE_YAW_STEP_DEG = 1.0
MAX_RAYS = 1500
"""Rays of the view near the target tested for seeing through a box pose, at most (evenly strided)."""
SEEN_THROUGH_COST_M2 = 4e-6
"""What one ray through the box costs, against the mean squared distance of the side points from
the box's faces the camera sees, m^2: two rays count as much as faces 2.8 mm off on average."""


def target_pose(
    points: np.ndarray,
    shape: Shape,
    camera_centre: np.ndarray,
    fallback: Pose2,
    floor_z_m: float,
    view_points: np.ndarray | None = None,
) -> Pose2:
    """The target's pose from its `points` (n, 3, world frame) and its known `shape`: a
    known-radius circle for a cylinder, a known-size rectangle for a box whose seen faces hold
    the side points and through which no ray of `view_points` (the whole view) passed. Any
    other shape, or a box its points do not fit, keeps `fallback` (the fitted model's pose)."""
    if isinstance(shape, Cylinder):
        return _cylinder_pose(points, shape, camera_centre)
    if isinstance(shape, Box):
        pose = _box_pose(points, shape, np.asarray(camera_centre, dtype=float), floor_z_m, view_points)
        return fallback if pose is None else pose
    return fallback


PART_TOLERANCE_M = 0.01
"""How far past the target's footprint and top an object seen where the target stands may reach
and still be taken for part of it (the fit of a few points errs by millimetres), m."""


def within_target(shape: Shape, pose: Pose2, target_shape: Shape, target_pose: Pose2) -> bool:
    """Whether an object fits inside the space the target takes at `target_pose` (its footprint
    and height grown by PART_TOLERANCE_M): nothing else can stand there, so it is the target seen
    in part (a sliver beside what hides it does not register as the target and is fitted as an
    unknown object)."""
    if shape.height_m > target_shape.height_m + PART_TOLERANCE_M:
        return False
    corners = footprint_polygon(shape, pose)
    return bool(footprint_contains(target_shape, target_pose, corners, PART_TOLERANCE_M).all())


def with_target_at(scene: Scene, pose: Pose2) -> tuple[Scene, tuple[str, ...]]:
    """The scene with its target at `pose` and without the objects that are part of it
    (`within_target`), and their ids. Planned with both, the target's grasp meets an object
    standing inside it, and no plan reaches it (random draw 0: the target, found, then hidden in
    part by a bottle placed beside it)."""
    target = scene.target.shape
    parts = tuple(o.id for o in scene.objects if within_target(o.shape, o.pose, target, pose))
    objects = tuple(o for o in scene.objects if o.id not in parts)
    placed = dataclasses.replace(scene, objects=objects, target=dataclasses.replace(scene.target, pose=pose))
    return placed, parts


def _cylinder_pose(points: np.ndarray, shape: Cylinder, camera_centre: np.ndarray) -> Pose2:
    side = points[points[:, 2] < points[:, 2].max() - SIDE_BELOW_TOP_M, :2]
    xy = side if len(side) >= 5 else points[:, :2]
    # The camera sees the near side: start the centre behind the points, away from the camera.
    mean = xy.mean(axis=0)
    away = mean - np.asarray(camera_centre[:2])
    c = mean + 0.7 * shape.radius_m * away / max(float(np.linalg.norm(away)), 1e-9)
    for _ in range(30):  # Gauss-Newton on the centre, radius fixed
        diff = xy - c
        d = np.maximum(np.linalg.norm(diff, axis=1), 1e-9)
        step, *_ = np.linalg.lstsq(-diff / d[:, None], -(d - shape.radius_m), rcond=None)
        c = c + step
        if np.abs(step).max() < 1e-7:
            break
    return canonical_pose(c[0], c[1], 0.0)


def _box_pose(
    points: np.ndarray, shape: Box, camera: np.ndarray, floor_z_m: float, view_points: np.ndarray | None
) -> Pose2 | None:
    length_m, width_m, height_m = shape.size_m
    side = points[points[:, 2] < floor_z_m + height_m - SIDE_BELOW_TOP_M, :2]
    if len(side) < 5:
        side = points[:, :2]
    rays = _rays_near(view_points, points, camera, floor_z_m, height_m, length_m + width_m)
    period = shape.symmetry_deg
    best: tuple[float, float, float, float] | None = None  # (cost, yaw, u centre, v centre)
    for yaw in np.arange(0.0, period, COARSE_YAW_STEP_DEG):
        best = _better(best, _best_at_yaw(float(yaw), points[:, :2], side, camera, rays, floor_z_m, shape))
    if best is None:
        return None
    for yaw in best[1] + np.arange(-COARSE_YAW_STEP_DEG, COARSE_YAW_STEP_DEG + 1e-9, FINE_YAW_STEP_DEG):
        best = _better(best, _best_at_yaw(float(yaw) % period, points[:, :2], side, camera, rays, floor_z_m, shape))
    _, yaw, uc, vc = best
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    return canonical_pose(c * uc - s * vc, s * uc + c * vc, yaw % period)


def _better(a, b):
    """The cheaper of two candidates; the first on a tie, so the result does not depend on noise in the last bit."""
    if b is None:
        return a
    if a is None or b[0] < a[0] - 1e-12:
        return b
    return a


def _rays_near(
    view_points: np.ndarray | None,
    points: np.ndarray,
    camera: np.ndarray,
    floor_z_m: float,
    height_m: float,
    reach_m: float,
) -> np.ndarray:
    """The view's points whose ray from the camera passes within `reach_m` of the target's points
    at the target's heights: the only rays a box pose near them could stop. (m, 3)."""
    if view_points is None or len(view_points) == 0:
        return np.zeros((0, 3))
    centre = points[:, :2].mean(axis=0)
    d = view_points - camera
    # Where each ray is nearest the target's centre in xy, clipped to the segment.
    dxy = d[:, :2]
    t = np.clip(((centre - camera[:2]) @ dxy.T) / np.maximum(np.einsum("ij,ij->i", dxy, dxy), 1e-12), 0.0, 1.0)
    near = np.linalg.norm(camera[:2] + t[:, None] * dxy - centre, axis=1) < reach_m
    z_at = camera[2] + t * d[:, 2]
    near &= (z_at > floor_z_m - reach_m) & (z_at < floor_z_m + height_m + reach_m)
    picked = view_points[near]
    stride = max(1, math.ceil(len(picked) / MAX_RAYS))
    return picked[::stride]


def _best_at_yaw(
    yaw_deg: float,
    xy: np.ndarray,
    side: np.ndarray,
    camera: np.ndarray,
    rays: np.ndarray,
    floor_z_m: float,
    shape: Box,
) -> tuple[float, float, float, float] | None:
    """The cheapest box pose at this yaw: its corner (a, b) in the box frame on a millimetre grid
    over every corner that keeps the points inside."""
    length_m, width_m, height_m = shape.size_m
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    R = np.array([[c, -s], [s, c]])  # columns: the box's u and v axes in the world
    local, side_local, cam = xy @ R, side @ R, camera[:2] @ R
    # A stray point or two (a pixel mixing the target's edge with what is behind it) may stick out.
    lo, hi = np.percentile(local, 1.0, axis=0), np.percentile(local, 99.0, axis=0)
    tol = INSIDE_TOLERANCE_M
    a_range = (hi[0] - length_m - tol, lo[0] + tol)
    b_range = (hi[1] - width_m - tol, lo[1] + tol)
    if a_range[0] > a_range[1] or b_range[0] > b_range[1]:
        return None  # the points span more than the box at this yaw
    a = np.arange(a_range[0], a_range[1] + 1e-9, POSITION_STEP_M)
    b = np.arange(b_range[0], b_range[1] + 1e-9, POSITION_STEP_M)
    su, sv = side_local[:, 0], side_local[:, 1]
    # Distance of each side point from each face the camera sees (inf where it does not see it).
    inf = np.inf
    du_lo = np.where((cam[0] < a)[:, None], np.abs(su[None, :] - a[:, None]), inf)  # (na, n)
    du_hi = np.where((cam[0] > a + length_m)[:, None], np.abs(su[None, :] - (a[:, None] + length_m)), inf)
    dv_lo = np.where((cam[1] < b)[:, None], np.abs(sv[None, :] - b[:, None]), inf)  # (nb, n)
    dv_hi = np.where((cam[1] > b + width_m)[:, None], np.abs(sv[None, :] - (b[:, None] + width_m)), inf)
    du = np.minimum(du_lo, du_hi)
    dv = np.minimum(dv_lo, dv_hi)
    d = np.minimum(du[:, None, :], dv[None, :, :])  # (na, nb, n)
    cost = np.mean(np.minimum(d, 0.05) ** 2, axis=2)
    if len(rays):
        cost = cost + SEEN_THROUGH_COST_M2 * _seen_through(rays, camera, R, a, b, floor_z_m, shape)
    # Along a face whose far end is hidden, every corner between the one the points allow and the
    # one the rays allow fits alike: take the middle of those, not the grid's first.
    best = float(cost.min())
    i, j = np.nonzero(cost <= best + TIE_M2)
    return best, yaw_deg, float(a[i].mean() + length_m / 2), float(b[j].mean() + width_m / 2)


def _seen_through(
    rays: np.ndarray, camera: np.ndarray, R: np.ndarray, a: np.ndarray, b: np.ndarray, floor_z_m: float, shape: Box
) -> np.ndarray:
    """How many rays (camera to each view point) pass through the box with corner (a[i], b[j]),
    shrunk by SEEN_THROUGH_SHRINK_M: (na, nb). Slabs per axis; u depends on a only, v on b only."""
    length_m, width_m, height_m = shape.size_m
    e = SEEN_THROUGH_SHRINK_M
    d3 = rays - camera
    du_dv = d3[:, :2] @ R
    cu_cv = camera[:2] @ R

    def slab(origin: float, direction: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Entry and exit parameters of each ray (columns) through each slab [lo, hi] (rows).
        with np.errstate(divide="ignore", invalid="ignore"):
            t0 = (lo[:, None] - origin) / direction[None, :]
            t1 = (hi[:, None] - origin) / direction[None, :]
        inside = (lo[:, None] <= origin) & (origin <= hi[:, None])
        parallel = np.abs(direction)[None, :] < 1e-12
        t_in = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(t0, t1))
        t_out = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(t0, t1))
        return t_in, t_out

    tu_in, tu_out = slab(cu_cv[0], du_dv[:, 0], a + e, a + length_m - e)  # (na, m)
    tv_in, tv_out = slab(cu_cv[1], du_dv[:, 1], b + e, b + width_m - e)  # (nb, m)
    z = np.array([floor_z_m + e]), np.array([floor_z_m + height_m - e])
    tz_in, tz_out = slab(camera[2], d3[:, 2], *z)  # (1, m)
    t_in = np.maximum(np.maximum(tu_in[:, None, :], tv_in[None, :, :]), np.maximum(tz_in[0], 0.0))
    t_out = np.minimum(np.minimum(tu_out[:, None, :], tv_out[None, :, :]), np.minimum(tz_out[0], 1.0))
    return np.sum(t_in < t_out, axis=2)
