"""The numpy reference implementations of the planner's scalar geometry kernels: the oracle
that `tamp.geometry`'s plain-float versions and `tamp.manipulation`'s extents are tested against."""

from __future__ import annotations

import math

import numpy as np

from tamp.geometry import Cylinder, Pose2, Shape, footprint_polygon, rotation2


def width_across(shape: Shape, rel_yaw_deg: float) -> float:
    if isinstance(shape, Cylinder):
        return 2 * shape.radius_m
    pts = shape.local_polygon() @ rotation2(math.radians(rel_yaw_deg)).T
    return float(pts[:, 1].max() - pts[:, 1].min())


def depth_along(shape: Shape, rel_yaw_deg: float) -> tuple[float, float]:
    if isinstance(shape, Cylinder):
        return -shape.radius_m, shape.radius_m
    pts = shape.local_polygon() @ rotation2(math.radians(rel_yaw_deg)).T
    return float(pts[:, 0].min()), float(pts[:, 0].max())


def footprint_distance(shape_a: Shape, pose_a: Pose2, shape_b: Shape, pose_b: Pose2) -> float:
    """Distance between two footprints; 0 when they touch or overlap."""
    ca, cb = isinstance(shape_a, Cylinder), isinstance(shape_b, Cylinder)
    if ca and cb:
        d = math.hypot(pose_a.x_m - pose_b.x_m, pose_a.y_m - pose_b.y_m)
        return max(0.0, d - shape_a.radius_m - shape_b.radius_m)
    if ca or cb:
        circ, cpose, poly_shape, ppose = (
            (shape_a, pose_a, shape_b, pose_b) if ca else (shape_b, pose_b, shape_a, pose_a)
        )
        poly = footprint_polygon(poly_shape, ppose)
        centre = np.array([cpose.x_m, cpose.y_m])
        if polygon_contains(poly, centre[None, :])[0]:
            return 0.0
        return max(0.0, point_polygon_distance(centre, poly) - circ.radius_m)
    pa, pb = footprint_polygon(shape_a, pose_a), footprint_polygon(shape_b, pose_b)
    return convex_polygon_distance(pa, pb)


def point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Distance from a point to a polygon's boundary."""
    best = math.inf
    n = len(poly)
    for i in range(n):
        best = min(best, point_segment_distance(p, poly[i], poly[(i + 1) % n]))
    return best


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0 else min(1.0, max(0.0, float((p - a) @ ab) / denom))
    return float(np.linalg.norm(p - (a + t * ab)))


def convex_polygon_distance(pa: np.ndarray, pb: np.ndarray) -> float:
    """Distance between convex polygons: 0 if they intersect (separating axis test)."""
    if _polygons_intersect(pa, pb):
        return 0.0
    best = math.inf
    for p in pa:
        best = min(best, point_polygon_distance(p, pb))
    for p in pb:
        best = min(best, point_polygon_distance(p, pa))
    return best


def _polygons_intersect(pa: np.ndarray, pb: np.ndarray) -> bool:
    for poly in (pa, pb):
        n = len(poly)
        for i in range(n):
            e = poly[(i + 1) % n] - poly[i]
            axis = np.array([-e[1], e[0]])
            a, b = pa @ axis, pb @ axis
            if a.max() < b.min() or b.max() < a.min():
                return False
    return True


def polygon_contains(poly: np.ndarray, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """`tamp.geometry.polygon_contains`, one edge at a time."""
    inside = np.ones(np.shape(xy)[:-1], dtype=bool)
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        length = math.hypot(e[0], e[1])
        # Signed distance to the left of the edge; inside means >= -margin.
        d = (e[0] * (xy[..., 1] - a[1]) - e[1] * (xy[..., 0] - a[0])) / length
        inside &= d >= -margin_m - 1e-12
    return inside
