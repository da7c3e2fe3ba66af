"""Planar geometry of the 2.5D world: poses, object shapes, footprints and their overlaps.

Objects stand on the shelf floor and are vertical extrusions of a convex footprint
(thesis 1.2), so every geometric question below is a 2D one plus a height.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Union

import numpy as np

CIRCLE_SEGMENTS = 64
"""Vertices of the polygon that stands for a circle where a polygon is needed (drawing, meshes)."""


@dataclass(frozen=True, slots=True)
class Pose2:
    """A pose on the shelf floor (thesis 3.3)."""

    x_m: float
    """Footprint centre, global x (into the shelf)."""
    y_m: float
    """Footprint centre, global y (to the left)."""
    yaw_deg: float = 0.0
    """Rotation about z, counter-clockwise."""

    @property
    def yaw_rad(self) -> float:
        return math.radians(self.yaw_deg)

    def as_list(self) -> list[float]:
        return [round(self.x_m, 6), round(self.y_m, 6), round(self.yaw_deg, 6)]


def canonical_pose(x_m: float, y_m: float, yaw_deg: float) -> Pose2:
    """A pose rounded to micrometres and microdegrees, so equal poses hash equal."""
    yaw = round(float(yaw_deg) % 360.0, 6)
    if yaw >= 360.0:
        yaw = 0.0
    return Pose2(round(float(x_m), 6) + 0.0, round(float(y_m), 6) + 0.0, yaw + 0.0)


def rotation2(yaw_rad: float) -> np.ndarray:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([[c, -s], [s, c]])


@dataclass(frozen=True, slots=True)
class Cylinder:
    """A vertical cylinder (bottles, cans)."""

    radius_m: float
    height_m: float

    @property
    def symmetry_deg(self) -> float:
        """Rotations that map the shape onto itself are multiples of this; 0 means every rotation."""
        return 0.0

    def local_polygon(self) -> np.ndarray:
        a = np.arange(CIRCLE_SEGMENTS) * (2 * math.pi / CIRCLE_SEGMENTS)
        return np.stack([self.radius_m * np.cos(a), self.radius_m * np.sin(a)], axis=1)

    @property
    def bounding_radius_m(self) -> float:
        return self.radius_m


@dataclass(frozen=True, slots=True)
class Box:
    """An upright cuboid; size is (x depth, y width, z height) in the object frame."""

    size_m: tuple[float, float, float]

    @property
    def height_m(self) -> float:
        return self.size_m[2]

    @property
    def symmetry_deg(self) -> float:
        return 90.0 if math.isclose(self.size_m[0], self.size_m[1]) else 180.0

    def local_polygon(self) -> np.ndarray:
        hx, hy = self.size_m[0] / 2, self.size_m[1] / 2
        return np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])

    @property
    def bounding_radius_m(self) -> float:
        return math.hypot(self.size_m[0], self.size_m[1]) / 2


@dataclass(frozen=True, slots=True)
class Prism:
    """A vertical extrusion of a convex, counter-clockwise footprint given in the object frame."""

    height_m: float
    footprint_m: tuple[tuple[float, float], ...]
    _radius_m: float = field(init=False, repr=False, compare=False, default=0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_radius_m", min_enclosing_circle_radius(np.asarray(self.footprint_m, dtype=float)))

    @property
    def symmetry_deg(self) -> float:
        return 360.0

    def local_polygon(self) -> np.ndarray:
        return np.asarray(self.footprint_m, dtype=float)

    @property
    def bounding_radius_m(self) -> float:
        return self._radius_m


Shape = Union[Cylinder, Box, Prism]


def distinct_yaws_deg(shape: Shape, yaw_step_deg: float) -> tuple[float, ...]:
    """The orientations on the yaw grid that differ for this shape (its symmetry folded)."""
    period = shape.symmetry_deg
    if period == 0.0:
        return (0.0,)
    n = max(1, int(round(period / yaw_step_deg)))
    return tuple(round(k * yaw_step_deg, 6) for k in range(n))


def footprint_polygon(shape: Shape, pose: Pose2) -> np.ndarray:
    """The footprint's vertices in the global frame (counter-clockwise), shape (n, 2)."""
    return shape.local_polygon() @ rotation2(pose.yaw_rad).T + np.array([pose.x_m, pose.y_m])


def footprint_contains(shape: Shape, pose: Pose2, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """Which of the points `xy` (..., 2) lie strictly inside the footprint grown by `margin_m`.

    Strictly (by more than a nanometre): a voxel centre on an object's face is not inside it,
    which is also what a ray cast to that centre finds.
    """
    local = (np.asarray(xy, dtype=float) - np.array([pose.x_m, pose.y_m])) @ rotation2(pose.yaw_rad)
    if isinstance(shape, Cylinder):
        r = shape.radius_m + margin_m
        return np.sqrt(np.einsum("...i,...i->...", local, local)) < r - 1e-9
    return polygon_contains(shape.local_polygon(), local, margin_m - 2e-9)


def polygon_contains(poly: np.ndarray, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """Points inside a convex counter-clockwise polygon grown by `margin_m` (by its edge lines)."""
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


def is_convex_ccw(poly: np.ndarray) -> bool:
    """True when the polygon has at least 3 vertices, turns left at each and is simple."""
    n = len(poly)
    if n < 3:
        return False
    total_turn = 0.0
    for i in range(n):
        a, b, c = poly[i], poly[(i + 1) % n], poly[(i + 2) % n]
        cross = (b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0])
        if cross <= 1e-12:
            return False
        ang1 = math.atan2(b[1] - a[1], b[0] - a[0])
        ang2 = math.atan2(c[1] - b[1], c[0] - b[0])
        total_turn += (ang2 - ang1) % (2 * math.pi)
    # A convex simple polygon turns exactly once around.
    return abs(total_turn - 2 * math.pi) < 1e-6


def min_enclosing_circle_radius(points: np.ndarray) -> float:
    """Radius of the smallest circle holding all points (brute force over pairs and triples)."""
    pts = np.asarray(points, dtype=float)
    best = math.inf
    n = len(pts)
    candidates: list[tuple[np.ndarray, float]] = []
    for i in range(n):
        for j in range(i + 1, n):
            c = (pts[i] + pts[j]) / 2
            candidates.append((c, float(np.linalg.norm(pts[i] - c))))
            for k in range(j + 1, n):
                circ = _circumcircle(pts[i], pts[j], pts[k])
                if circ is not None:
                    candidates.append(circ)
    for c, r in candidates:
        if r < best and np.all(np.linalg.norm(pts - c, axis=1) <= r + 1e-9):
            best = r
    return best if math.isfinite(best) else 0.0


def _circumcircle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float] | None:
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    if abs(d) < 1e-15:
        return None
    aa, bb, cc = a @ a, b @ b, c @ c
    ux = (aa * (b[1] - c[1]) + bb * (c[1] - a[1]) + cc * (a[1] - b[1])) / d
    uy = (aa * (c[0] - b[0]) + bb * (a[0] - c[0]) + cc * (b[0] - a[0])) / d
    centre = np.array([ux, uy])
    return centre, float(np.linalg.norm(a - centre))


def footprints_overlap(shape_a: Shape, pose_a: Pose2, shape_b: Shape, pose_b: Pose2, gap_m: float = 0.0) -> bool:
    """True when the footprints touch, overlap, or are closer than `gap_m`."""
    d = footprint_distance(shape_a, pose_a, shape_b, pose_b)
    return d <= 0.0 or d < gap_m


def footprint_distance(shape_a: Shape, pose_a: Pose2, shape_b: Shape, pose_b: Pose2) -> float:
    """Distance between two footprints; 0 when they touch or overlap."""
    ca, cb = isinstance(shape_a, Cylinder), isinstance(shape_b, Cylinder)
    if ca and cb:
        d = math.hypot(pose_a.x_m - pose_b.x_m, pose_a.y_m - pose_b.y_m)
        return max(0.0, d - shape_a.radius_m - shape_b.radius_m)
    if ca or cb:
        circ, cpose, poly_shape, ppose = (shape_a, pose_a, shape_b, pose_b) if ca else (shape_b, pose_b, shape_a, pose_a)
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
