"""The shelf cell's bounds from one head cloud and a rough prior on its location (thesis 3.1).

The cell is an axis-aligned cuboid open at the front. Its inner faces are planes whose
normals point into the cell: the floor (up), the side walls (+y on the right, -y on the
left), the back wall (-x); the front edges of the boards face the robot (-x). Each bound is
the mode of the coordinate over the points of the surfaces with that normal, refined by a
median of the points near the mode, so objects' faces (smaller than the boards) do not pull
it. The top bound is the lower edge of the top board's front face: its underside is not in
view from a camera above it.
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

    @classmethod
    def around(cls, workspace: Workspace, margin_m: float) -> WorkspacePrior:
        lo = tuple(float(v) - margin_m for v in workspace.min_m)
        hi = tuple(float(v) + margin_m for v in workspace.max_m)
        return cls(lo, hi)  # type: ignore[arg-type]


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


def detect_workspace(
    points_world: np.ndarray, camera_centre: np.ndarray, prior: WorkspacePrior, voxel_m: float = 0.01
) -> Workspace:
    """The cell's inner bounds from the points of one view, in the world frame."""
    lo, hi = np.asarray(prior.min_m), np.asarray(prior.max_m)
    keep = np.all((points_world >= lo) & (points_world <= hi), axis=1)
    pts, _ = voxel_down(points_world[keep], np.zeros((int(keep.sum()), 3)), DOWNSAMPLE_M)
    if len(pts) < 200:
        raise PerceptionError(
            f"workspace: {len(pts)} points inside the prior box {prior.min_m}..{prior.max_m}; is the shelf in view?"
        )
    n = normals(pts, NORMAL_RADIUS_M, towards=camera_centre)
    mid = (lo + hi) / 2
    up = n[:, 2] > AXIS_COS
    lower = pts[:, 2] < mid[2]
    z0 = _mode(pts[up & lower, 2], "shelf floor (upward surfaces in the lower half)")
    inside_z = (pts[:, 2] > z0 + 0.01) & (pts[:, 2] < hi[2] - 0.01)
    y1 = _mode(pts[(n[:, 1] < -AXIS_COS) & (pts[:, 1] > mid[1]) & inside_z, 1], "left wall")
    y0 = _mode(pts[(n[:, 1] > AXIS_COS) & (pts[:, 1] < mid[1]) & inside_z, 1], "right wall")
    inside_y = (pts[:, 1] > y0 + 0.01) & (pts[:, 1] < y1 - 0.01)
    facing = n[:, 0] < -AXIS_COS
    # The back wall is the deepest large surface facing the robot; boxes' front faces are shallower.
    back = pts[facing & inside_y & inside_z & (pts[:, 0] > mid[0]), 0]
    x1 = _mode(back, "back wall")
    front_band = facing & inside_y & (pts[:, 0] < mid[0])
    x0 = _mode(pts[front_band & (pts[:, 2] < z0), 0], "front edge of the floor board")
    # The top board's front face spans the opening's width; objects' faces near the front do not.
    edge = front_band & (np.abs(pts[:, 0] - x0) < 0.006) & (pts[:, 2] > z0 + 0.02)
    z_bins = np.floor((pts[edge, 2] - z0) / BIN_M).astype(int)
    y_cells = np.floor((pts[edge, 1] - y0) / 0.01).astype(int)
    n_cells = max(1, int((y1 - y0) / 0.01))
    wide = [b for b in np.unique(z_bins) if len(np.unique(y_cells[z_bins == b])) > 0.5 * n_cells]
    if not wide:
        raise PerceptionError("workspace: the top board's front edge is not in view")
    on_top_board = edge.copy()
    on_top_board[edge] = z_bins >= min(wide)
    z1 = float(np.percentile(pts[on_top_board, 2], 1.0))
    if not (x1 - x0 > 0.05 and y1 - y0 > 0.05 and z1 - z0 > 0.05):
        raise PerceptionError(
            f"workspace: implausible bounds x {x0:.3f}..{x1:.3f}, y {y0:.3f}..{y1:.3f}, z {z0:.3f}..{z1:.3f}"
        )
    r = lambda v: round(float(v), 4)  # noqa: E731 - tenth-of-a-millimetre output, stable in YAML
    return Workspace((r(x0), r(y0), r(z0)), (r(x1), r(y1), r(z1)), voxel_m)
