"""Planar geometry of the 2.5D world: poses, object shapes, footprints and their overlaps.

Objects stand on the shelf floor and are vertical extrusions of a convex footprint
(thesis 1.2), so every geometric question below is a 2D one plus a height.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

try:  # the compiled kernels (setup.py); their Python versions below give the same bits
    from tamp import _geometry_kernels as _compiled
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled = None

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
    return Pose2(*canonical_xy(x_m, y_m), canonical_yaw(yaw_deg))


def canonical_xy(x_m: float, y_m: float) -> tuple[float, float]:
    """`canonical_pose`'s position: rounded to micrometres, no negative zero."""
    return round(float(x_m), 6) + 0.0, round(float(y_m), 6) + 0.0


def canonical_yaw(yaw_deg: float) -> float:
    """`canonical_pose`'s yaw: in [0, 360), rounded to microdegrees, no negative zero."""
    yaw = round(float(yaw_deg) % 360.0, 6)
    if yaw >= 360.0:
        yaw = 0.0
    return yaw + 0.0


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
    _hash: int = field(init=False, repr=False, compare=False, default=0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_radius_m", min_enclosing_circle_radius(np.asarray(self.footprint_m, dtype=float)))
        # Shapes are keys of the planner's caches: hash the vertices once, not at every lookup.
        object.__setattr__(self, "_hash", hash((self.height_m, self.footprint_m)))

    def __hash__(self) -> int:
        return self._hash

    @property
    def symmetry_deg(self) -> float:
        return 360.0

    def local_polygon(self) -> np.ndarray:
        return np.asarray(self.footprint_m, dtype=float)

    @property
    def bounding_radius_m(self) -> float:
        return self._radius_m


Shape = Cylinder | Box | Prism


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


EDGE_TOLERANCE_M = 1e-5
"""A point counts as inside a footprint only when it lies inside by more than this, m: the one
rule for grid cells on an edge, everywhere (objects' cells, the target's, clearances). A face on
a voxel-centre plane, or micrometres either side of it, leaves that plane's centres outside, so
a result does not change when an input moves by a micrometre there; a ray cast to such a centre
finds it outside as well."""


def footprint_contains(shape: Shape, pose: Pose2, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """Which of the points `xy` (..., 2) lie inside the footprint grown by `margin_m`, by more
    than EDGE_TOLERANCE_M."""
    if isinstance(shape, Cylinder):
        # A disc does not turn: its yaw is left out, so equal discs give equal cells at any yaw.
        d = np.asarray(xy, dtype=float) - np.array([pose.x_m, pose.y_m])
        r = shape.radius_m + margin_m
        return np.sqrt(np.einsum("...i,...i->...", d, d)) < r - EDGE_TOLERANCE_M
    local = (np.asarray(xy, dtype=float) - np.array([pose.x_m, pose.y_m])) @ rotation2(pose.yaw_rad)
    return polygon_contains(shape.local_polygon(), local, margin_m - EDGE_TOLERANCE_M)


def polygon_contains(poly: np.ndarray, xy: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """Points inside a convex counter-clockwise polygon grown by `margin_m` (by its edge lines)."""
    xy = np.asarray(xy, dtype=float)
    return _polygon_unions([np.asarray(poly, dtype=float)], [range(1)], xy.reshape(-1, 2), -margin_m - 1e-12)[
        0
    ].reshape(xy.shape[:-1])


def _polygon_unions(polys: list[np.ndarray], groups: list, points: np.ndarray, threshold: float) -> np.ndarray:
    """Per group of the polygons (indices into `polys`), which of the points (n, 2) lie inside one
    of them: for every edge of it, the signed distance to its left >= `threshold`. (groups, n) bools."""
    out = np.zeros((len(groups), len(points)), dtype=bool)
    if _compiled is not None:
        polys = [p if p.flags.c_contiguous and p.dtype == np.float64 else np.ascontiguousarray(p, float) for p in polys]
        _compiled.polygon_unions(np.ascontiguousarray(points, dtype=float), polys, list(groups), threshold, out)
        return out
    verts = np.concatenate(polys)
    e = np.concatenate([np.concatenate((p[1:], p[:1])) for p in polys]) - verts
    length = np.array([math.hypot(ex, ey) for ex, ey in e.tolist()])
    starts = np.cumsum([0] + [len(p) for p in polys])
    x, y = points[:, 0].reshape(1, -1), points[:, 1].reshape(1, -1)
    # Signed distance to the left of each edge (one row per edge).
    d = (e[:, :1] * (y - verts[:, 1:]) - e[:, 1:] * (x - verts[:, :1])) / length[:, None]
    ok = d >= threshold
    each = [ok[starts[k] : starts[k + 1]].all(axis=0) for k in range(len(polys))]
    for g, group in enumerate(groups):
        for k in group:
            out[g] |= each[k]
    return out


def grid_polygon_mask(poly: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """`polygon_contains(poly, cells)` for a grid of cell centres (nx, ny, 2) sorted along both
    axes, evaluated only inside the polygon's bounding box: the same points get the same
    arithmetic, the rest are outside."""
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    return _grid_window(cells, lo[0], hi[0], lo[1], hi[1], lambda window: polygon_contains(poly, window))


def grid_polygons_mask(polys: list[np.ndarray], cells: np.ndarray) -> np.ndarray:
    """The union of `polygon_contains(p, cells)` over convex polygons, evaluated at once over the
    cells inside their common bounding box (one array operation per step for all edges)."""
    return grid_polygon_unions(polys, [range(len(polys))], cells)[0]


def grid_polygon_unions(polys: list[np.ndarray], groups: list, cells: np.ndarray) -> list[np.ndarray]:
    """`grid_polygons_mask` of each group of the polygons (indices into `polys`), the same bits,
    from one evaluation of every edge over the cells in the bounding box of them all."""
    nx, ny = cells.shape[:2]
    outs = np.zeros((len(groups), nx, ny), dtype=bool)
    verts = np.concatenate(polys)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    window = _window(cells, lo[0], hi[0], lo[1], hi[1])
    if window is not None:
        i0, i1, j0, j1 = window
        # The same arithmetic per edge and point as polygon_contains.
        inside = _polygon_unions(polys, groups, cells[i0:i1, j0:j1].reshape(-1, 2), -1e-12)
        outs[:, i0:i1, j0:j1] = inside.reshape(len(groups), i1 - i0, j1 - j0)
    return list(outs)


def grid_footprint_mask(shape: Shape, pose: Pose2, cells: np.ndarray, margin_m: float = 0.0) -> np.ndarray:
    """`footprint_contains(shape, pose, cells, margin_m)` for a grid of cell centres (nx, ny, 2),
    evaluated only within reach of the grown footprint."""
    reach = _grown_reach_m(shape, margin_m)
    return _grid_window(
        cells,
        pose.x_m - reach,
        pose.x_m + reach,
        pose.y_m - reach,
        pose.y_m + reach,
        lambda window: footprint_contains(shape, pose, window, margin_m),
    )


def _grid_window(cells: np.ndarray, x_lo: float, x_hi: float, y_lo: float, y_hi: float, inside) -> np.ndarray:
    nx, ny = cells.shape[:2]
    out = np.zeros((nx, ny), dtype=bool)
    window = _window(cells, x_lo, x_hi, y_lo, y_hi)
    if window is not None:
        i0, i1, j0, j1 = window
        out[i0:i1, j0:j1] = inside(cells[i0:i1, j0:j1])
    return out


def _window(cells: np.ndarray, x_lo: float, x_hi: float, y_lo: float, y_hi: float) -> tuple[int, int, int, int] | None:
    """The index ranges of the grid's cells that may lie in [x_lo, x_hi] x [y_lo, y_hi], or None."""
    nx, ny = cells.shape[:2]
    slack = 1e-6  # beyond every tolerance of the containment tests
    # The grid is uniform: the window from the spacing, a cell wider on each side than it needs
    # (a cell evaluated in vain costs nothing but time; one left out would be wrong).
    x0, y0 = float(cells[0, 0, 0]), float(cells[0, 0, 1])
    vx = float(cells[1, 0, 0]) - x0 if nx > 1 else 1.0
    vy = float(cells[0, 1, 1]) - y0 if ny > 1 else 1.0
    i0, i1 = max(0, math.floor((x_lo - slack - x0) / vx)), min(nx, math.ceil((x_hi + slack - x0) / vx) + 1)
    j0, j1 = max(0, math.floor((y_lo - slack - y0) / vy)), min(ny, math.ceil((y_hi + slack - y0) / vy) + 1)
    return (i0, i1, j0, j1) if i0 < i1 and j0 < j1 else None


@functools.lru_cache(maxsize=1024)
def _grown_reach_m(shape: Shape, margin_m: float) -> float:
    """A radius about the pose that holds the footprint grown by `margin_m` along its edge lines:
    each vertex moves out by margin / sin(half its interior angle)."""
    if isinstance(shape, Cylinder):
        return shape.radius_m + max(0.0, margin_m)
    poly = local_vertices(shape)
    n = len(poly)
    reach = footprint_reach_m(shape)
    if margin_m <= 0:
        return reach
    least = math.pi
    for i in range(n):
        (ax, ay), (bx, by), (cx, cy) = poly[i - 1], poly[i], poly[(i + 1) % n]
        u, v = (ax - bx, ay - by), (cx - bx, cy - by)
        least = min(
            least, math.acos(max(-1.0, min(1.0, (u[0] * v[0] + u[1] * v[1]) / (math.hypot(*u) * math.hypot(*v)))))
        )
    return reach + margin_m / math.sin(least / 2)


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


# The planner asks these small questions (a few vertices) hundreds of thousands of times: they
# work on plain floats, where numpy's per-call overhead would cost ten times the arithmetic.
Vertices = tuple[tuple[float, float], ...]


@functools.lru_cache(maxsize=256)
def local_vertices(shape: Shape) -> Vertices:
    """The footprint's vertices in the object frame as plain floats (a pure function of the shape)."""
    return tuple((float(x), float(y)) for x, y in shape.local_polygon())


@functools.lru_cache(maxsize=256)
def footprint_reach_m(shape: Shape) -> float:
    """The farthest footprint vertex's distance from the object's origin, m."""
    return max(math.hypot(x, y) for x, y in local_vertices(shape))


def placement_key(shape: Shape, pose: Pose2) -> object:
    """What a footprint's floor cells, shadows and approach corridors depend on: the pose, or for
    a cylinder its centre alone (a cache key; a disc's yaw changes none of them)."""
    return (pose.x_m, pose.y_m) if isinstance(shape, Cylinder) else pose


def footprint_vertices(shape: Shape, pose: Pose2) -> Vertices:
    """`footprint_polygon` as plain floats, counter-clockwise."""
    c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
    px, py = pose.x_m, pose.y_m
    return tuple((x * c + y * -s + px, x * s + y * c + py) for x, y in local_vertices(shape))
