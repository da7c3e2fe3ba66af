"""Possible hidden-target poses HT, the reveal condition and the reveal state (thesis 4.2.3).

2.5D (DESIGN.md): the target stands on the floor, so a pose is possible when every floor
cell of its footprint is unknown in all layers below the target's height (an erosion of a
2D map by the footprint) and its footprint overlaps no object (checked exactly). A pose is
revealed when enough of its footprint is seen above half the target's height: the floor cells
with a seen voxel of that band, counted over the pose's footprint cells in one gather, reach
`min_seen_cells`. One cell is the thesis's rule (a perfect detector); the robot file's
`reveal_min_area_m2` asks for the area perception's detector needs, since a target seen by a
sliver is not recognised (benchmarks/reveal_detector.py measures where it is).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from tamp.footprint_distance import footprint_overlap_m
from tamp.geometry import Box, Cylinder, Pose2, Shape, distinct_yaws_deg, footprint_contains, footprint_polygon
from tamp.world import Workspace


@dataclass(frozen=True)
class RevealState:
    """Which poses of HT have been revealed: an immutable bitset (bit i is pose i)."""

    bits: int
    n: int

    @classmethod
    def none(cls, n: int) -> RevealState:
        return cls(0, n)

    @property
    def count(self) -> int:
        return self.bits.bit_count()

    @property
    def remaining(self) -> int:
        return self.n - self.count

    @property
    def complete(self) -> bool:
        return self.count == self.n

    def union(self, bits: int) -> RevealState:
        return RevealState(self.bits | bits, self.n)

    def newly_revealed(self, bits: int) -> int:
        """How many of `bits` were not revealed yet."""
        return (bits & ~self.bits).bit_count()

    def mask(self) -> np.ndarray:
        """The state as a bool array of length n."""
        raw = self.bits.to_bytes((self.n + 7) // 8 or 1, "little")
        return np.unpackbits(np.frombuffer(raw, dtype=np.uint8), bitorder="little")[: self.n].astype(bool)


def bits_from_mask(mask: np.ndarray) -> int:
    """A bool array as an integer bitset (element i is bit i)."""
    return int.from_bytes(np.packbits(np.asarray(mask, dtype=bool), bitorder="little").tobytes(), "little")


def footprint_offsets(shape: Shape, yaw_deg: float, voxel_m: float) -> np.ndarray:
    """Cell offsets (dx, dy) whose centres lie in the footprint centred on a cell centre."""
    reach = int(math.ceil(shape.bounding_radius_m / voxel_m)) + 1
    r = np.arange(-reach, reach + 1)
    dx, dy = np.meshgrid(r, r, indexing="ij")
    xy = np.stack([dx, dy], axis=-1) * voxel_m
    inside = footprint_contains(shape, Pose2(0.0, 0.0, yaw_deg), xy)
    return np.stack([dx[inside], dy[inside]], axis=1)


@dataclass(frozen=True, eq=False)
class HiddenPoses:
    """HT: the target poses that lie only in unknown space, in a fixed order."""

    ix: np.ndarray
    """Cell index along x of each pose's centre."""
    iy: np.ndarray
    """Cell index along y."""
    yaw_deg: np.ndarray
    """Orientation on the yaw grid, symmetry folded."""
    xy_m: np.ndarray
    """(n, 2) centre positions, global frame."""
    cells: np.ndarray
    """Flat floor-cell indices (ix * ny + iy) of every pose's footprint, concatenated."""
    cell_start: np.ndarray
    """Start of each pose's run in `cells`."""
    grid_xy: tuple[int, int]
    """Floor grid (nx, ny)."""
    band: slice
    """Voxel layers strictly between half and full target height: the reveal band."""
    min_seen_cells: np.ndarray
    """(n,) floor cells of each pose's footprint a view must see in the band to reveal it (>= 1)."""

    @property
    def n(self) -> int:
        return len(self.ix)

    def pose(self, i: int) -> Pose2:
        return Pose2(float(self.xy_m[i, 0]), float(self.xy_m[i, 1]), float(self.yaw_deg[i]))

    def subset(self, mask: np.ndarray) -> HiddenPoses:
        """The poses selected by a bool mask, in the same order."""
        mask = np.asarray(mask, dtype=bool)
        lengths = np.diff(np.append(self.cell_start, len(self.cells)))
        keep_cells = np.repeat(mask, lengths)
        new_lengths = lengths[mask]
        start = (
            np.concatenate([[0], np.cumsum(new_lengths)[:-1]]).astype(np.int64)
            if len(new_lengths)
            else new_lengths.astype(np.int64)
        )
        return HiddenPoses(
            self.ix[mask],
            self.iy[mask],
            self.yaw_deg[mask],
            self.xy_m[mask],
            self.cells[keep_cells],
            start,
            self.grid_xy,
            self.band,
            self.min_seen_cells[mask],
        )

    @functools.cached_property
    def thesis_rule(self) -> bool:
        """Whether one seen cell reveals every pose (the thesis's perfect detector)."""
        return bool((self.min_seen_cells <= 1).all())

    def revealed_by_cells(self, band_seen: np.ndarray) -> np.ndarray:
        """(n,) which poses the flat per-floor-cell map "some band voxel is seen" reveals."""
        if self.n == 0:
            return np.zeros(0, dtype=bool)
        if self.thesis_rule:
            return np.logical_or.reduceat(band_seen[self.cells], self.cell_start)
        return np.add.reduceat(band_seen[self.cells].astype(np.int32), self.cell_start) >= self.min_seen_cells

    def min_over_cells(self, cell_values: np.ndarray) -> np.ndarray:
        """(n,) the least of a per-floor-cell value over each pose's footprint."""
        if self.n == 0:
            return np.zeros(0, dtype=cell_values.dtype)
        return np.minimum.reduceat(cell_values.ravel()[self.cells], self.cell_start)

    def revealed(self, visible: np.ndarray) -> np.ndarray:
        """(n,) which poses a view reveals: at least `min_seen_cells` of their footprint cells have a
        seen voxel in the reveal band."""
        if self.n == 0:
            return np.zeros(0, dtype=bool)
        return self.revealed_by_cells(visible[:, :, self.band].any(axis=2).ravel())

    def revealed_bits(self, visible: np.ndarray) -> int:
        return bits_from_mask(self.revealed(visible))

    def cell_counts(self) -> np.ndarray:
        """(nx, ny) how many poses cover each floor cell (the hidden-pose density)."""
        counts = np.bincount(self.cells, minlength=self.grid_xy[0] * self.grid_xy[1])
        return counts.reshape(self.grid_xy)

    def cell_mask(self, mask: np.ndarray) -> np.ndarray:
        """(nx, ny) the floor cells covered by the poses selected by `mask`."""
        out = np.zeros(self.grid_xy[0] * self.grid_xy[1], dtype=bool)
        if self.n:
            lengths = np.diff(np.append(self.cell_start, len(self.cells)))
            out[self.cells[np.repeat(np.asarray(mask, dtype=bool), lengths)]] = True
        return out.reshape(self.grid_xy)


def reveal_band(workspace: Workspace, target: Shape) -> slice:
    """Layers whose centre is above half the target's height and below its top."""
    v = workspace.voxel_m
    half = target.height_m / 2
    first = int(math.floor(half / v - 0.5 + 1e-9)) + 1  # first layer with centre strictly above half
    return slice(max(0, first), workspace.layers_below(target.height_m))


OVERLAP_TOLERANCE_M = 0.001
"""A pose of HT overlaps no object's footprint by more than this, m (perception's millimetres)."""


def possible_target_poses(
    workspace: Workspace,
    target: Shape,
    unknown: np.ndarray,
    yaw_step_deg: float,
    obstacles: Sequence[tuple[Shape, Pose2]] = (),
    overlap_tolerance_m: float = OVERLAP_TOLERANCE_M,
    reveal_min_area_m2: float = 0.0,
) -> HiddenPoses:
    """HT from an (nx, ny, nl) unknown-voxel map whose layers start at the floor (4.2.3): the poses
    whose footprint cells are all unknown (the fast filter) and whose footprint, checked exactly,
    overlaps none of `obstacles` by more than `overlap_tolerance_m`. The voxel map alone lets a
    disc reach up to half a voxel into an object whose face passes just beside a cell centre.

    A pose is revealed once a view sees `reveal_min_area_m2` of its footprint (in whole cells, at
    least one, at most the footprint's own); 0 is the thesis's one voxel."""
    nx, ny = unknown.shape[:2]
    nl = workspace.layers_below(target.height_m)
    if unknown.shape[2] < nl:
        raise ValueError(f"need {nl} layers below the target's height, got {unknown.shape[2]}")
    free = unknown[:, :, :nl].all(axis=2)
    v = workspace.voxel_m
    xs, ys = workspace.centres(0), workspace.centres(1)
    ix_all, iy_all, yaw_all, cells_all, lengths = [], [], [], [], []
    for yaw in distinct_yaws_deg(target, yaw_step_deg):
        offsets = footprint_offsets(target, yaw, v)
        poly = footprint_polygon(target, Pose2(0.0, 0.0, yaw))
        if isinstance(target, Cylinder):
            lo = np.array([-target.radius_m, -target.radius_m])
            hi = -lo
        else:
            lo, hi = poly.min(axis=0), poly.max(axis=0)
        # Centres whose whole footprint is inside the workspace walls.
        ok_x = (xs + lo[0] >= workspace.min_m[0] - 1e-9) & (xs + hi[0] <= workspace.max_m[0] + 1e-9)
        ok_y = (ys + lo[1] >= workspace.min_m[1] - 1e-9) & (ys + hi[1] <= workspace.max_m[1] + 1e-9)
        possible = ok_x[:, None] & ok_y[None, :]
        for dx, dy in offsets:
            possible &= _shifted(free, int(dx), int(dy))
        pix, piy = np.nonzero(possible)
        keep = _clear_of(target, yaw, xs[pix], ys[piy], obstacles, overlap_tolerance_m)
        pix, piy = pix[keep], piy[keep]
        if len(pix) == 0:
            continue
        cells = ((pix[:, None] + offsets[None, :, 0]) * ny + (piy[:, None] + offsets[None, :, 1])).ravel()
        ix_all.append(pix)
        iy_all.append(piy)
        yaw_all.append(np.full(len(pix), yaw))
        cells_all.append(cells)
        lengths.append(np.full(len(pix), len(offsets)))
    if not ix_all:
        empty = np.zeros(0, dtype=np.int64)
        return HiddenPoses(
            empty, empty, np.zeros(0), np.zeros((0, 2)), empty, empty, (nx, ny), reveal_band(workspace, target), empty
        )
    ix = np.concatenate(ix_all)
    iy = np.concatenate(iy_all)
    lengths_arr = np.concatenate(lengths)
    start = np.concatenate([[0], np.cumsum(lengths_arr)[:-1]]).astype(np.int64)
    xy = np.column_stack([np.round(xs[ix], 6), np.round(ys[iy], 6)])
    wanted = max(1, math.ceil(reveal_min_area_m2 / (v * v) - 1e-9))
    return HiddenPoses(
        ix,
        iy,
        np.concatenate(yaw_all),
        xy,
        np.concatenate(cells_all),
        start,
        (nx, ny),
        reveal_band(workspace, target),
        np.minimum(lengths_arr, wanted).astype(np.int64),
    )


def _clear_of(
    target: Shape,
    yaw_deg: float,
    x_m: np.ndarray,
    y_m: np.ndarray,
    obstacles: Sequence[tuple[Shape, Pose2]],
    tolerance_m: float,
) -> np.ndarray:
    """Which target poses overlap no obstacle by more than `tolerance_m`; only the poses within
    reach of an obstacle's bounding circle are checked exactly."""
    keep = np.ones(len(x_m), dtype=bool)
    for shape, pose in obstacles:
        reach = target.bounding_radius_m + shape.bounding_radius_m - tolerance_m
        near = np.flatnonzero(np.hypot(x_m - pose.x_m, y_m - pose.y_m) < reach)
        for i in near.tolist():
            if (
                keep[i]
                and footprint_overlap_m(target, Pose2(float(x_m[i]), float(y_m[i]), yaw_deg), shape, pose) > tolerance_m
            ):
                keep[i] = False
    return keep


def _shifted(grid: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """out[i, j] = grid[i + dx, j + dy], False outside."""
    out = np.zeros_like(grid)
    nx, ny = grid.shape
    xs_dst = slice(max(0, -dx), min(nx, nx - dx))
    ys_dst = slice(max(0, -dy), min(ny, ny - dy))
    xs_src = slice(max(0, dx), min(nx, nx + dx))
    ys_src = slice(max(0, dy), min(ny, ny + dy))
    out[xs_dst, ys_dst] = grid[xs_src, ys_src]
    return out


def cell_boxes(cells: np.ndarray, workspace: Workspace, height_m: float) -> tuple[tuple[Box, Pose2], ...]:
    """Upright boxes covering exactly the True floor cells, `height_m` tall: where the target may
    still stand, as obstacles for the motion layer. Each run of cells along y becomes a box,
    merged with the same run in the rows behind it; in grid order, so the same cells always
    give the same boxes."""
    v = workspace.voxel_m
    x0, y0 = workspace.min_m[0], workspace.min_m[1]
    open_runs: dict[tuple[int, int], int] = {}  # (j0, j1) -> first row
    boxes = []

    def close(run: tuple[int, int], i0: int, i1: int) -> None:
        (j0, j1) = run
        size = ((i1 - i0) * v, (j1 - j0) * v, height_m)
        boxes.append(((i0, j0), Box(size), Pose2(x0 + (i0 + i1) / 2 * v, y0 + (j0 + j1) / 2 * v, 0.0)))

    for i in range(cells.shape[0] + 1):
        row = cells[i] if i < cells.shape[0] else np.zeros(cells.shape[1], dtype=bool)
        edges = np.flatnonzero(np.diff(np.concatenate(([0], row.astype(np.int8), [0]))))
        runs = set(zip(edges[::2].tolist(), edges[1::2].tolist()))
        for run in [r for r in open_runs if r not in runs]:
            close(run, open_runs.pop(run), i)
        for run in runs:
            open_runs.setdefault(run, i)
    return tuple((box, pose) for _, box, pose in sorted(boxes, key=lambda b: b[0]))
