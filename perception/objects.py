"""Objects from a head cloud: board removal, Euclidean clustering, primitive fits (thesis 3.2, 3.3).

Every object stands on the shelf floor, so each fit is a 2D one on the points' footprint plus a
height. A cluster is a cylinder when a RANSAC circle through its side points leaves an
E_rms (3.2) under the sensor's noise; a cuboid when its side points lie on planes parallel or
perpendicular to the major side plane (3.2.1); otherwise the convex hull of its points'
footprint, a prism. Poses follow 3.3: cylinders at their axis with yaw 0, cuboids at the
bounding rectangle's centre with the major plane's normal as yaw on the 5-degree grid,
prisms at their footprint's centroid with yaw 0 (a prism's first observation defines its frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from perception.pointcloud import clusters, normals, voxel_down
from tamp.geometry import Box, Cylinder, Pose2, Prism, Shape, canonical_pose, is_convex_ccw
from tamp.world import Workspace

DOWNSAMPLE_M = 0.004
CLUSTER_EPS_M = 0.012
MIN_CLUSTER_POINTS = 40
WALL_MARGIN_M = 0.015
"""Points this close to a board belong to the board (the base's pose error included)."""
MIN_THICKNESS_M = 0.012
"""A cluster thinner than this across its footprint is a fragment of a board, not an object."""
FLOOR_MARGIN_M = 0.006
NORMAL_RADIUS_M = 0.012
CIRCLE_INLIER_M = 0.003
CYLINDER_RMS_M = 0.0025
"""E_rms threshold (3.2): a few times the depth noise at shelf range."""
CYLINDER_RADIUS_M = (0.01, 0.09)
CURVED_OVER_FLAT = 1.5
"""A cylinder's side points sit this many times farther (rms) from their best line than from its
circle, at least: a flat face seen across a few centimetres fits a wide circle just as well."""
MAX_ARC_GAP_DEG = 45.0
"""The side points a cylinder is fitted to cover their arc without a gap wider than this: a face
and a fragment of another object a circle happens to pass through are not one round object."""
LINE_INLIER_M = 0.002
CUBOID_ANGLE_DEG = 3.0
CUBOID_SCORE = 0.9
CUBOID_FILL = 0.9
"""Area of the footprint's hull over its bounding rectangle's, at least, for a cuboid."""
MAX_PRISM_VERTICES = 10
MIN_TURN_AREA_M2 = 1e-5
"""A hull vertex whose triangle with its neighbours is smaller than this (x2) is dropped."""

Kind = Literal["cylinder", "box", "prism"]


@dataclass(frozen=True, eq=False)
class PerceivedObject:
    """One segmented object: its points, its fitted model and the fit's quality."""

    points: np.ndarray
    """(n, 3) world frame, downsampled, m."""
    rgb: np.ndarray
    """(n, 3) float 0-255."""
    kind: Kind
    shape: Shape
    pose: Pose2
    fit_rms_m: float
    """E_rms of the cylinder fit (for every kind: how round it is), m."""

    @property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    @property
    def mean_rgb(self) -> np.ndarray:
        return self.rgb.mean(axis=0)


def segment(points_world: np.ndarray, rgb: np.ndarray, workspace: Workspace) -> list[tuple[np.ndarray, np.ndarray]]:
    """Points inside the cell away from the boards, downsampled and clustered; largest first."""
    (x0, y0, z0), (x1, y1, z1) = workspace.min_m, workspace.max_m
    m = WALL_MARGIN_M
    p = points_world
    keep = (
        (p[:, 0] > x0)
        & (p[:, 0] < x1 - m)
        & (p[:, 1] > y0 + m)
        & (p[:, 1] < y1 - m)
        & (p[:, 2] > z0 + FLOOR_MARGIN_M)
        & (p[:, 2] < z1 - m)
    )
    if keep.sum() < MIN_CLUSTER_POINTS:
        return []
    pts, col = voxel_down(p[keep], rgb[keep], DOWNSAMPLE_M)
    labels = clusters(pts, CLUSTER_EPS_M, 10)
    out = []
    for k in range(labels.max() + 1):
        sel = labels == k
        if sel.sum() >= MIN_CLUSTER_POINTS and _thickness(pts[sel, :2]) >= MIN_THICKNESS_M:
            out.append((pts[sel], col[sel]))
    # Order by footprint position, so the same scene gives the same order (labels are arbitrary).
    out.sort(key=lambda pc: (round(float(pc[0][:, 0].mean()), 3), round(float(pc[0][:, 1].mean()), 3)))
    return out


def _thickness(xy: np.ndarray) -> float:
    """Extent of footprint points across their principal axis."""
    q = xy - xy.mean(axis=0)
    _, _, vt = np.linalg.svd(q, full_matrices=False)
    return float(np.ptp(q @ vt[-1]))


def perceive_objects(
    points_world: np.ndarray,
    rgb: np.ndarray,
    workspace: Workspace,
    camera_centre: np.ndarray,
    rng: np.random.Generator,
    yaw_step_deg: float = 5.0,
) -> list[PerceivedObject]:
    """Every object in the cell with its fitted model, ordered by position (x, then y)."""
    return [
        fit_object(pts, col, workspace.min_m[2], camera_centre, rng, yaw_step_deg)
        for pts, col in segment(points_world, rgb, workspace)
    ]


def fit_object(
    points: np.ndarray,
    rgb: np.ndarray,
    floor_z_m: float,
    camera_centre: np.ndarray,
    rng: np.random.Generator,
    yaw_step_deg: float = 5.0,
) -> PerceivedObject:
    """The primitive model of one cluster (3.2.1), falling back to its convex hull."""
    top_z = float(np.percentile(points[:, 2], 99.5))
    height = round(max(0.01, top_z - floor_z_m), 3)
    n = normals(points, NORMAL_RADIUS_M, towards=camera_centre)
    side = np.abs(n[:, 2]) < 0.3
    side_xy = points[side, :2] if side.sum() >= 10 else points[:, :2]
    centre, radius, rms, inliers = fit_circle(side_xy, rng)
    if (
        CYLINDER_RADIUS_M[0] <= radius <= CYLINDER_RADIUS_M[1]
        and rms < CYLINDER_RMS_M
        and inliers > 0.9
        and round_from(side_xy, centre, camera_centre[:2], rms)
    ):
        shape: Shape = Cylinder(round(radius, 4), height)
        return PerceivedObject(points, rgb, "cylinder", shape, canonical_pose(centre[0], centre[1], 0.0), rms)
    normal_deg, score = major_side_plane(side_xy, rng)
    xy = points[:, :2]
    yaw = round(normal_deg / yaw_step_deg) * yaw_step_deg % 180.0
    c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    local = xy @ np.array([[c, -s], [s, c]])  # rows: (along the normal, along the plane)
    lo, hi = local.min(axis=0), local.max(axis=0)
    # A cuboid's footprint fills its bounding rectangle; a skewed prism seen face-on does not.
    fill = _polygon_area(hull_polygon(xy, max_vertices=64)) / max(float(np.prod(hi - lo)), 1e-9)
    if score >= CUBOID_SCORE and fill >= CUBOID_FILL:
        mid = (lo + hi) / 2
        cx, cy = c * mid[0] - s * mid[1], s * mid[0] + c * mid[1]
        size = (round(float(hi[0] - lo[0]), 4), round(float(hi[1] - lo[1]), 4), height)
        return PerceivedObject(points, rgb, "box", Box(size), canonical_pose(cx, cy, yaw), rms)
    poly = hull_polygon(xy)
    centroid = polygon_centroid(poly)
    local = _rounded_convex(poly - centroid)
    return PerceivedObject(
        points, rgb, "prism", Prism(height, local), canonical_pose(centroid[0], centroid[1], 0.0), rms
    )


def round_from(xy: np.ndarray, centre: np.ndarray, camera_xy: np.ndarray, circle_rms_m: float) -> bool:
    """Whether side points a circle fits are of a round object: the circle's centre lies beyond
    them from the camera (a view sees the near side of a round object), they curve (farther from
    their best line than from the circle, `CURVED_OVER_FLAT`), and they cover their arc without a
    gap (`MAX_ARC_GAP_DEG`)."""
    if np.linalg.norm(centre - camera_xy) <= float(np.median(np.linalg.norm(xy - camera_xy, axis=1))):
        return False
    spread = np.linalg.svd(xy - xy.mean(axis=0), compute_uv=False)
    if spread[1] / math.sqrt(len(xy)) < CURVED_OVER_FLAT * circle_rms_m:
        return False
    angles = np.sort(np.degrees(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0])))
    gaps = np.sort(np.diff(np.append(angles, angles[0] + 360.0)))
    return len(gaps) < 2 or float(gaps[-2]) <= MAX_ARC_GAP_DEG  # the widest gap is the side no view saw


def fit_circle(
    xy: np.ndarray, rng: np.random.Generator, iterations: int = 200
) -> tuple[np.ndarray, float, float, float]:
    """RANSAC circle, refined by least squares on its inliers: centre, radius, E_rms, inlier share."""
    n = len(xy)
    best, best_count = None, -1
    for _ in range(iterations):
        a, b, c = xy[rng.choice(n, 3, replace=False)]
        circ = _circle_through(a, b, c)
        if circ is None or circ[1] > 0.2:
            continue
        count = int(np.sum(np.abs(np.linalg.norm(xy - circ[0], axis=1) - circ[1]) < CIRCLE_INLIER_M))
        if count > best_count:
            best, best_count = circ, count
    if best is None:
        return np.zeros(2), math.inf, math.inf, 0.0
    centre, radius = best
    for _ in range(3):
        d = np.linalg.norm(xy - centre, axis=1)
        inl = np.abs(d - radius) < CIRCLE_INLIER_M
        if inl.sum() < 3:
            break
        centre, radius = _least_squares_circle(xy[inl], centre)
    d = np.linalg.norm(xy - centre, axis=1)
    rms = float(np.sqrt(np.mean((d - radius) ** 2)))  # E_rms over every point (3.2)
    return centre, float(radius), rms, float(np.mean(np.abs(d - radius) < CIRCLE_INLIER_M))


def _circle_through(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float] | None:
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-12:
        return None
    ux = ((a @ a) * (b[1] - c[1]) + (b @ b) * (c[1] - a[1]) + (c @ c) * (a[1] - b[1])) / d
    uy = ((a @ a) * (c[0] - b[0]) + (b @ b) * (a[0] - c[0]) + (c @ c) * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def _least_squares_circle(xy: np.ndarray, centre: np.ndarray) -> tuple[np.ndarray, float]:
    # Geometric fit by Gauss-Newton on (cx, cy, r), started at the RANSAC circle.
    c = centre.astype(float).copy()
    r = float(np.mean(np.linalg.norm(xy - c, axis=1)))
    for _ in range(10):
        diff = xy - c
        d = np.maximum(np.linalg.norm(diff, axis=1), 1e-12)
        J = np.column_stack([-diff[:, 0] / d, -diff[:, 1] / d, -np.ones(len(d))])
        step, *_ = np.linalg.lstsq(J, -(d - r), rcond=None)
        c, r = c + step[:2], r + step[2]
        if np.abs(step).max() < 1e-7:
            break
    return c, float(r)


def major_side_plane(xy: np.ndarray, rng: np.random.Generator, iterations: int = 150) -> tuple[float, float]:
    """The vertical plane with most side points (its normal's yaw, deg) and the cuboid score:
    the share of side points on planes parallel or perpendicular to it (3.2.1)."""
    remaining = xy
    lines: list[tuple[float, int]] = []  # (direction deg, points)
    while len(remaining) >= 10 and len(lines) < 4:
        direction, inl = _ransac_line(remaining, rng, iterations)
        if inl.sum() < max(10, 0.05 * len(xy)):
            break
        lines.append((direction, int(inl.sum())))
        remaining = remaining[~inl]
    if not lines:
        return 0.0, 0.0
    major = lines[0][0]
    aligned = 0
    for direction, count in lines:
        off = (direction - major) % 90.0
        if min(off, 90.0 - off) <= CUBOID_ANGLE_DEG:
            aligned += count
    return (major + 90.0) % 180.0, aligned / len(xy)


def _ransac_line(xy: np.ndarray, rng: np.random.Generator, iterations: int) -> tuple[float, np.ndarray]:
    best = np.zeros(len(xy), dtype=bool)
    best_dir = 0.0
    for _ in range(iterations):
        i, j = rng.choice(len(xy), 2, replace=False)
        d = xy[j] - xy[i]
        norm = np.linalg.norm(d)
        if norm < 0.01:
            continue
        nrm = np.array([-d[1], d[0]]) / norm
        inl = np.abs((xy - xy[i]) @ nrm) < LINE_INLIER_M
        if inl.sum() > best.sum():
            best, best_dir = inl, math.degrees(math.atan2(d[1], d[0]))
    if best.sum() >= 2:
        # Refine the direction by the principal axis of the inliers.
        q = xy[best] - xy[best].mean(axis=0)
        _, _, vt = np.linalg.svd(q, full_matrices=False)
        best_dir = math.degrees(math.atan2(vt[0, 1], vt[0, 0]))
    return best_dir % 180.0, best


def hull_polygon(xy: np.ndarray, max_vertices: int = MAX_PRISM_VERTICES) -> np.ndarray:
    """The convex hull of footprint points, counter-clockwise, reduced to `max_vertices` by
    dropping the vertex whose removal loses the least area."""
    try:
        hull = ConvexHull(xy)
    except QhullError:
        c = xy.mean(axis=0)
        return c + np.array([[-0.005, -0.005], [0.005, -0.005], [0.005, 0.005], [-0.005, 0.005]])
    poly = xy[hull.vertices]  # counter-clockwise in 2D
    while len(poly) > 3:
        prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
        loss = np.abs(
            (poly[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) - (nxt[:, 0] - prev[:, 0]) * (poly[:, 1] - prev[:, 1])
        )
        # Drop near-collinear vertices too: rounded to 0.1 mm they could break strict convexity.
        if len(poly) <= max_vertices and loss.min() > MIN_TURN_AREA_M2:
            break
        poly = np.delete(poly, int(np.argmin(loss)), axis=0)
    return poly


def _rounded_convex(poly: np.ndarray) -> tuple[tuple[float, float], ...]:
    """Vertices rounded to 0.1 mm, dropping the flattest vertex while rounding broke convexity."""
    while True:
        r = np.round(poly, 4)
        if len(r) <= 3 or is_convex_ccw(r):
            return tuple((float(x), float(y)) for x, y in r)
        prev, nxt = np.roll(poly, 1, axis=0), np.roll(poly, -1, axis=0)
        loss = np.abs(
            (poly[:, 0] - prev[:, 0]) * (nxt[:, 1] - prev[:, 1]) - (nxt[:, 0] - prev[:, 0]) * (poly[:, 1] - prev[:, 1])
        )
        poly = np.delete(poly, int(np.argmin(loss)), axis=0)


def _polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)) / 2)


def polygon_centroid(poly: np.ndarray) -> np.ndarray:
    x, y = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = cross.sum() / 2
    if abs(area) < 1e-12:
        return poly.mean(axis=0)
    return np.array([((x + xn) * cross).sum() / (6 * area), ((y + yn) * cross).sum() / (6 * area)])
