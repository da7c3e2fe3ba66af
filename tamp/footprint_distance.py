"""Distances between footprints on the floor (discs and convex polygons): how far apart, whether
closer than a gap, how deep they overlap. The planner asks these small questions hundreds of
thousands of times, so they work on plain floats (`geometry.footprint_vertices`)."""

from __future__ import annotations

import math

from tamp.geometry import Cylinder, Pose2, Shape, Vertices, footprint_vertices

try:  # the compiled kernel (setup.py); the Python version below gives the same answers
    from tamp._geometry_kernels import polygons_closer_than as _compiled_closer_than
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled_closer_than = None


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
        circ, cpose, poly_shape, ppose = (
            (shape_a, pose_a, shape_b, pose_b) if ca else (shape_b, pose_b, shape_a, pose_a)
        )
        return polygon_disc_distance(footprint_vertices(poly_shape, ppose), (cpose.x_m, cpose.y_m), circ.radius_m)
    return convex_polygon_distance(footprint_vertices(shape_a, pose_a), footprint_vertices(shape_b, pose_b))


def polygon_disc_distance(poly: Vertices, centre: tuple[float, float], radius_m: float) -> float:
    """Distance between a convex polygon and a disc; 0 when they touch or overlap."""
    if point_in_convex(centre, poly):
        return 0.0
    return max(0.0, point_polygon_distance(centre, poly) - radius_m)


def footprints_closer_than(shape_a: Shape, pose_a: Pose2, shape_b: Shape, pose_b: Pose2, gap_m: float) -> bool:
    """`footprint_distance(...) < gap_m`, the same answer to the bit, stopping at the first vertex
    and edge closer than the gap (a push's contact search asks only this)."""
    if isinstance(shape_a, Cylinder) or isinstance(shape_b, Cylinder):
        return footprint_distance(shape_a, pose_a, shape_b, pose_b) < gap_m
    pa, pb = list(footprint_vertices(shape_a, pose_a)), list(footprint_vertices(shape_b, pose_b))
    return polygons_closer_than(pa, pb, gap_m)


def polygons_closer_than(pa: list[tuple[float, float]], pb: list[tuple[float, float]], gap_m: float) -> bool:
    """`footprints_closer_than` of two convex polygons given by their vertices."""
    if _compiled_closer_than is not None:
        return _compiled_closer_than(pa, pb, gap_m)
    return polygons_closer_than_py(pa, pb, gap_m)


def polygons_closer_than_py(pa: list[tuple[float, float]], pb: list[tuple[float, float]], gap_m: float) -> bool:
    """`polygons_closer_than` in Python: the compiled kernel's reference."""
    if gap_m <= 0.0:
        return False  # nothing is closer than no gap, not even an overlap (0 < gap)
    # Bounding boxes apart by more than the gap (and far more than rounding): neither do the
    # polygons overlap nor does a vertex come within the gap of an edge. The answer is the same.
    reach = gap_m * (1.0 + 1e-6) + 1e-9
    ax, ay = [p[0] for p in pa], [p[1] for p in pa]
    bx, by = [p[0] for p in pb], [p[1] for p in pb]
    if min(ax) > max(bx) + reach or min(bx) > max(ax) + reach or min(ay) > max(by) + reach or min(by) > max(ay) + reach:
        return False
    if _polygons_intersect(pa, pb):
        return 0.0 < gap_m
    return _vertex_closer_than(pa, pb, gap_m) or _vertex_closer_than(pb, pa, gap_m)


def _vertex_closer_than(points: list[tuple[float, float]], poly: list[tuple[float, float]], gap_m: float) -> bool:
    """Whether some point is closer than `gap_m` to an edge of `poly`, with the arithmetic of
    `_vertices_to_edges_sq`: the distance is sqrt of the least square, and sqrt is monotonic, so
    a square far below the gap's square decides at once and a near tie takes the root."""
    if gap_m <= 0.0:
        return False
    bound = gap_m * gap_m * (1.0 + 1e-9)
    # A point outside an edge's bounding box grown by (a hair more than) the gap is farther than
    # the gap from the edge, whatever the rounding below: skipped, the answer unchanged.
    reach = gap_m * (1.0 + 1e-6)
    n = len(poly)
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        x_lo, x_hi = (ax - reach, bx + reach) if ax < bx else (bx - reach, ax + reach)
        y_lo, y_hi = (ay - reach, by + reach) if ay < by else (by - reach, ay + reach)
        abx, aby = bx - ax, by - ay
        denom = abx * abx + aby * aby
        for px, py in points:
            if px < x_lo or px > x_hi or py < y_lo or py > y_hi:
                continue
            t = 0.0 if denom == 0 else min(1.0, max(0.0, ((px - ax) * abx + (py - ay) * aby) / denom))
            dx, dy = px - (ax + t * abx), py - (ay + t * aby)
            d = dx * dx + dy * dy
            if d < bound and math.sqrt(d) < gap_m:
                return True
    return False


def footprint_overlap_m(shape_a: Shape, pose_a: Pose2, shape_b: Shape, pose_b: Pose2) -> float:
    """How deep two footprints overlap: the shortest translation that separates them, m (0 when
    they are apart or touch). Exact for discs and convex polygons (separating axes)."""
    ca, cb = isinstance(shape_a, Cylinder), isinstance(shape_b, Cylinder)
    if ca and cb:
        d = math.hypot(pose_a.x_m - pose_b.x_m, pose_a.y_m - pose_b.y_m)
        return max(0.0, shape_a.radius_m + shape_b.radius_m - d)
    if ca or cb:
        circ, cpose, poly_shape, ppose = (
            (shape_a, pose_a, shape_b, pose_b) if ca else (shape_b, pose_b, shape_a, pose_a)
        )
        poly = footprint_vertices(poly_shape, ppose)
        centre = (cpose.x_m, cpose.y_m)
        d = point_polygon_distance(centre, poly)
        signed = -d if point_in_convex(centre, poly) else d  # of the centre to the polygon's boundary
        return max(0.0, circ.radius_m - signed)
    pa, pb = footprint_vertices(shape_a, pose_a), footprint_vertices(shape_b, pose_b)
    depth = math.inf
    for poly in (pa, pb):
        n = len(poly)
        for i in range(n):
            ex, ey = poly[(i + 1) % n][0] - poly[i][0], poly[(i + 1) % n][1] - poly[i][1]
            length = math.hypot(ex, ey)
            a = [(-ey * x + ex * y) / length for x, y in pa]
            b = [(-ey * x + ex * y) / length for x, y in pb]
            depth = min(depth, max(a) - min(b), max(b) - min(a))
            if depth <= 0.0:
                return 0.0
    return depth


def point_in_convex(p: tuple[float, float], poly: Vertices) -> bool:
    """Whether a point lies in a convex counter-clockwise polygon (its boundary included), as
    `polygon_contains` decides it."""
    n = len(poly)
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        if (ex * (p[1] - ay) - ey * (p[0] - ax)) / math.hypot(ex, ey) < -1e-12:
            return False
    return True


def point_polygon_distance(p, poly) -> float:
    """Distance from a point to a polygon's boundary."""
    best = math.inf
    n = len(poly)
    for i in range(n):
        best = min(best, point_segment_distance(p, poly[i], poly[(i + 1) % n]))
    return best


def point_segment_distance(p, a, b) -> float:
    px, py = float(p[0]), float(p[1])
    ax, ay = float(a[0]), float(a[1])
    abx, aby = float(b[0]) - ax, float(b[1]) - ay
    denom = abx * abx + aby * aby
    t = 0.0 if denom == 0 else min(1.0, max(0.0, ((px - ax) * abx + (py - ay) * aby) / denom))
    return math.hypot(px - (ax + t * abx), py - (ay + t * aby))


def convex_polygon_distance(pa, pb) -> float:
    """Distance between convex polygons: 0 if they intersect (separating axis test)."""
    pa = [(float(x), float(y)) for x, y in pa]
    pb = [(float(x), float(y)) for x, y in pb]
    if _polygons_intersect(pa, pb):
        return 0.0
    return math.sqrt(min(_vertices_to_edges_sq(pa, pb), _vertices_to_edges_sq(pb, pa)))


def _vertices_to_edges_sq(points: list[tuple[float, float]], poly: list[tuple[float, float]]) -> float:
    """The least squared distance from any of `points` to any edge of `poly`: the arithmetic of
    `point_segment_distance`, with each edge's vector computed once (the hot loop of pushes)."""
    n = len(poly)
    edges = []
    for i in range(n):
        ax, ay = poly[i]
        bx, by = poly[(i + 1) % n]
        abx, aby = bx - ax, by - ay
        edges.append((ax, ay, abx, aby, abx * abx + aby * aby))
    best = math.inf
    for px, py in points:
        for ax, ay, abx, aby, denom in edges:
            t = 0.0 if denom == 0 else min(1.0, max(0.0, ((px - ax) * abx + (py - ay) * aby) / denom))
            dx, dy = px - (ax + t * abx), py - (ay + t * aby)
            d = dx * dx + dy * dy
            if d < best:
                best = d
    return best


def _polygons_intersect(pa, pb) -> bool:
    for poly in (pa, pb):
        n = len(poly)
        for i in range(n):
            ex, ey = poly[(i + 1) % n][0] - poly[i][0], poly[(i + 1) % n][1] - poly[i][1]
            # The edge's normal (-ey, ex) as the separating axis.
            a = [-ey * x + ex * y for x, y in pa]
            b = [-ey * x + ex * y for x, y in pb]
            if max(a) < min(b) or max(b) < min(a):
                return False
    return True
