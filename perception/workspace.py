"""The shelf cell's bounds from one head cloud and a rough prior on its location (thesis 3.1).

The cell is an axis-aligned cuboid open at the front. Its inner faces are planes whose
normals point into the cell: the floor (up), the side walls (+y on the right, -y on the
left), the back wall (-x); the front edges of the boards face the robot (-x). Each bound is
the mode of the coordinate over the points of the surfaces with that normal, refined by a
median of the points near the mode, so objects' faces (smaller than the boards) do not pull
it; the floor's is the lowest upward level that spans half the cell across or in depth (a wide
box's top can show more points than the floor behind the objects). The top bound is the lower
edge of the top board's front face: its underside is not in view from a camera above it. A
fixed head camera does not see every board of every cell (a floor far below it, a top board
above it): `estimate_cell` then takes those bounds from the scene file's cell and names them,
so a run warns and goes on rather than ending.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.pointcloud import normals, voxel_down
from tamp.errors import PerceptionError
from tamp.world import Workspace

DOWNSAMPLE_M = 0.005
NORMAL_RADIUS_M = 0.015
AXIS_COS = 0.95
"""A normal within 18 degrees of an axis counts as that axis."""
BIN_M = 0.002


@dataclass(frozen=True)
class WorkspacePrior:
    """Where the cell roughly is: a box that contains it, a few centimetres too large."""

    min_m: tuple[float, float, float]
    max_m: tuple[float, float, float]
    margin_m: float = 0.0
    """How much larger than the cell the box is on each side, m."""

    @classmethod
    def around(cls, workspace: Workspace, margin_m: float) -> WorkspacePrior:
        lo = tuple(float(v) - margin_m for v in workspace.min_m)
        hi = tuple(float(v) + margin_m for v in workspace.max_m)
        return cls(lo, hi, margin_m)  # type: ignore[arg-type]


def _mode(values: np.ndarray, what: str, window_m: float = 0.005) -> float:
    if len(values) < 20:
        raise PerceptionError(f"workspace: too few points on the {what} ({len(values)}) to find it")
    lo, hi = values.min(), values.max()
    nbins = max(1, int(np.ceil((hi - lo) / BIN_M)))
    counts, edges = np.histogram(values, bins=nbins, range=(lo, lo + nbins * BIN_M))
    # Smooth over neighbouring bins so noise spreading one plane over two bins does not split it.
    smooth = np.convolve(counts, np.ones(3), mode="same")
    peak = (edges[np.argmax(smooth)] + edges[np.argmax(smooth) + 1]) / 2
    near = values[np.abs(values - peak) <= window_m]
    return float(np.median(near))


@dataclass(frozen=True)
class CellEstimate:
    """The cell one view found, and the bounds it could not see, taken from the scene file's cell."""

    workspace: Workspace
    from_prior: tuple[str, ...]
    """Names of the bounds taken from the prior cell (empty when the view found them all)."""


def prior_warning(from_prior: tuple[str, ...]) -> str:
    """One line for the bounds a view could not see (a run's warning, `tamp perceive`'s)."""
    which = "that bound is" if len(from_prior) == 1 else "those bounds are"
    return f"warning: the view does not show the cell's {', '.join(from_prior)}; {which} the scene file's"


class _Bounds:
    """Each bound found from the points or, where a view cannot see its board, the prior cell's."""

    def __init__(self, fallback: Workspace | None) -> None:
        self.fallback = fallback
        self.from_prior: list[str] = []

    def find(self, what: str, axis: int, upper: bool, values: np.ndarray) -> float:
        try:
            return _mode(values, what)
        except PerceptionError:
            if self.fallback is None:
                raise
            self.from_prior.append(what)
            return float((self.fallback.max_m if upper else self.fallback.min_m)[axis])


def _floor_heights(up: np.ndarray, width_m: float, depth_m: float, window_m: float = 0.005) -> np.ndarray:
    """The heights of the upward points for the floor's mode: those at the lowest level that spans
    more than half the opening's width or half the cell's depth in 1 cm cells, or none when no
    level does. The floor board spans the cell and everything stands on it. Behind the objects a
    view sees it in strips: in random draw 36 over 17 of the 36 centimetres across, but 29 of the
    30 in depth, while the top of a 20 cm wide box at the front, higher, spans 21 across and showed
    more points. The tops of objects on a floor the camera cannot see are each an object wide."""
    z = up[:, 2]
    if len(z) < 20:
        return z
    bins = np.floor((z - z.min()) / BIN_M).astype(int)
    for b in np.unique(bins):  # from the lowest
        at = np.abs(z - (z.min() + (b + 0.5) * BIN_M)) <= window_m
        if at.sum() < 20:
            continue
        across = len(np.unique(np.floor(up[at, 1] / 0.01))) > 0.5 * width_m / 0.01
        deep = len(np.unique(np.floor(up[at, 0] / 0.01))) > 0.5 * depth_m / 0.01
        if across or deep:
            # the whole of that level (its noise spreads a few millimetres) for the mode
            return z[np.abs(z - np.median(z[at])) <= 2 * window_m]
    return z[:0]


def detect_workspace(
    points_world: np.ndarray, camera_centre: np.ndarray, prior: WorkspacePrior, voxel_m: float = 0.01
) -> Workspace:
    """The cell's inner bounds from the points of one view, in the world frame."""
    return estimate_cell(points_world, camera_centre, prior, voxel_m).workspace


def estimate_cell(
    points_world: np.ndarray,
    camera_centre: np.ndarray,
    prior: WorkspacePrior,
    voxel_m: float = 0.01,
    fallback: Workspace | None = None,
) -> CellEstimate:
    """The cell's inner bounds from the points of one view. A bound whose board the view does not
    show (a floor below the camera's field of view, a top board above it) is `fallback`'s, and
    named in `from_prior`; without a fallback it is a PerceptionError naming the board."""
    lo, hi = np.asarray(prior.min_m), np.asarray(prior.max_m)
    keep = np.all((points_world >= lo) & (points_world <= hi), axis=1)
    pts, _ = voxel_down(points_world[keep], np.zeros((int(keep.sum()), 3)), DOWNSAMPLE_M)
    if len(pts) < 200:
        message = (
            f"workspace: {len(pts)} points inside the prior box {prior.min_m}..{prior.max_m}; is the shelf in view?"
        )
        if fallback is None:
            raise PerceptionError(message)
        return CellEstimate(fallback, ("every bound",))
    bounds = _Bounds(fallback)
    n = normals(pts, NORMAL_RADIUS_M, towards=camera_centre)
    mid = (lo + hi) / 2
    up = n[:, 2] > AXIS_COS
    lower = pts[:, 2] < mid[2]
    width_m, depth_m = (hi[:2] - lo[:2]) - 2 * prior.margin_m
    z0 = bounds.find(
        "shelf floor (upward surfaces in the lower half)",
        2,
        False,
        _floor_heights(pts[up & lower], float(width_m), float(depth_m)),
    )
    inside_z = (pts[:, 2] > z0 + 0.01) & (pts[:, 2] < hi[2] - 0.01)
    y1 = bounds.find("left wall", 1, True, pts[(n[:, 1] < -AXIS_COS) & (pts[:, 1] > mid[1]) & inside_z, 1])
    y0 = bounds.find("right wall", 1, False, pts[(n[:, 1] > AXIS_COS) & (pts[:, 1] < mid[1]) & inside_z, 1])
    inside_y = (pts[:, 1] > y0 + 0.01) & (pts[:, 1] < y1 - 0.01)
    facing = n[:, 0] < -AXIS_COS
    # The back wall is the deepest large surface facing the robot; boxes' front faces are shallower.
    x1 = bounds.find("back wall", 0, True, pts[facing & inside_y & inside_z & (pts[:, 0] > mid[0]), 0])
    front_band = facing & inside_y & (pts[:, 0] < mid[0])
    front = pts[front_band & (pts[:, 2] < z0), 0]
    if len(front) < 20:
        # The floor board's front edge is below the view (a low floor): the top board's front face
        # stands in the same plane, the most common one facing the robot in the upper half.
        front = pts[front_band & (pts[:, 2] > mid[2]), 0]
    x0 = bounds.find("front edge of the floor board", 0, False, front)
    z1 = _top_edge(pts, front_band, x0, y0, y1, z0)
    if z1 is None:
        if fallback is None:
            raise PerceptionError("workspace: the top board's front edge is not in view")
        bounds.from_prior.append("top board's front edge")
        z1 = float(fallback.max_m[2])
    if not (x1 - x0 > 0.05 and y1 - y0 > 0.05 and z1 - z0 > 0.05):
        raise PerceptionError(
            f"workspace: implausible bounds x {x0:.3f}..{x1:.3f}, y {y0:.3f}..{y1:.3f}, z {z0:.3f}..{z1:.3f}"
        )
    r = lambda v: round(float(v), 4)  # noqa: E731 - tenth-of-a-millimetre output, stable in YAML
    return CellEstimate(Workspace((r(x0), r(y0), r(z0)), (r(x1), r(y1), r(z1)), voxel_m), tuple(bounds.from_prior))


def _top_edge(pts: np.ndarray, front_band: np.ndarray, x0: float, y0: float, y1: float, z0: float) -> float | None:
    """The lower edge of the top board's front face, which spans the opening's width (objects' faces
    near the front do not); None when it is not in view."""
    edge = front_band & (np.abs(pts[:, 0] - x0) < 0.006) & (pts[:, 2] > z0 + 0.02)
    z_bins = np.floor((pts[edge, 2] - z0) / BIN_M).astype(int)
    y_cells = np.floor((pts[edge, 1] - y0) / 0.01).astype(int)
    n_cells = max(1, int((y1 - y0) / 0.01))
    wide = [b for b in np.unique(z_bins) if len(np.unique(y_cells[z_bins == b])) > 0.5 * n_cells]
    if not wide:
        return None
    on_top_board = edge.copy()
    on_top_board[edge] = z_bins >= min(wide)
    return float(np.percentile(pts[on_top_board, 2], 1.0))
