"""Where a held object may be put: a grid of placement sites over the shelf floor (cell centres
every `placement_step_m`), each with the floor cells within the placement clearance as bits,
so the search checks a placement against the other objects with one AND. The sites depend on
the robot pose, the shape and the held orientation only, and are computed once for each.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tamp.cache import BoundedCache, CacheTables
from tamp.corridor_reach import mask_bits
from tamp.geometry import (
    Cylinder,
    Pose2,
    Shape,
    canonical_xy,
    canonical_yaw,
    footprint_contains,
    grid_footprint_mask,
    placement_key,
)
from tamp.manipulation import ArmGeometry, snap_yaw
from tamp.world import Workspace, inside_workspace

_UNSET = object()
"""A cache's "not computed yet" (None is an answer: a site outside the shelf)."""


class PlacementGrid:
    """The placement sites of one cell for one robot's candidate poses, and footprints as floor cells."""

    def __init__(
        self,
        workspace: Workspace,
        robot_poses: Sequence[Pose2],
        arm: ArmGeometry,
        placement_step_m: float,
        placement_clearance_m: float,
        wall_clearance_m: float,
        cache_entries: int,
    ) -> None:
        self.workspace, self.robot_poses, self.arm = workspace, tuple(robot_poses), arm
        self.placement_clearance_m, self.wall_clearance_m = placement_clearance_m, wall_clearance_m
        # Cell centres every `stride` cells, so footprints rasterise by shifting a precomputed kernel.
        stride = max(1, int(round(placement_step_m / workspace.voxel_m)))
        nx, ny = workspace.shape[:2]
        first = stride // 2
        self._place_grid = [
            (ix, iy) + workspace.cell_centre(ix, iy)
            for ix in range(first, nx, stride)
            for iy in range(first, ny, stride)
        ]
        self._cells = workspace.cell_xy()
        self._kernels: dict[tuple, SiteKernel] = {}
        self._sites = BoundedCache(4096)
        self._site_tables = CacheTables(cache_entries)  # by shape: each site's cells, keyed by (cell, yaw)
        self._reachable: dict[int, list] = {}
        self._footprint_bits_cache = BoundedCache(cache_entries)
        self._footprint_cache = BoundedCache(cache_entries)

    def sites(self, robot_pose: int, shape: Shape, rel_yaw_deg: float) -> list[tuple[Pose2, int]]:
        """Grid placements in reach and inside the shelf, each with the floor cells within the
        placement clearance (bits of the flat cell index): the part of `placements` that does not
        depend on the other objects, computed once per (robot pose, shape, held orientation).
        Each pose is `ArmGeometry.place_pose` of its site."""
        key = (robot_pose, shape, rel_yaw_deg)
        hit = self._sites.get(key)
        if hit is not None:
            return hit
        step = self.arm.yaw_step_deg
        cells_of = self._site_tables.of(shape)
        disc = isinstance(shape, Cylinder)
        hit = []
        for ix, iy, x, y, approach_deg in self._reachable_sites(robot_pose):
            yaw = canonical_yaw(snap_yaw(approach_deg + rel_yaw_deg, step))
            site = (ix, iy) if disc else (ix, iy, yaw)
            cells = cells_of.get(site, _UNSET)
            pose = Pose2(x, y, yaw)
            if cells is _UNSET:
                cells = cells_of.put(site, self._site_cells(shape, pose, ix, iy))
            if cells is not None:
                hit.append((pose, cells))
        self._sites.put(key, hit)
        return hit

    def _reachable_sites(self, robot_pose: int) -> list[tuple[int, int, float, float, float]]:
        """The placement grid's cells (ix, iy, x, y, approach yaw in degrees) in the arm's reach
        from a robot pose, x and y canonical (`geometry.canonical_pose`)."""
        hit = self._reachable.get(robot_pose)
        if hit is None:
            robot = self.robot_poses[robot_pose]
            hit = self._reachable[robot_pose] = [
                (ix, iy, *canonical_xy(x, y), self.arm.approach_yaw_deg(robot, x, y))
                for ix, iy, x, y in self._place_grid
                if self.arm.in_reach(robot, x, y)
            ]
        return hit

    def _site_cells(self, shape: Shape, pose: Pose2, ix: int, iy: int) -> int | None:
        """The cells within the placement clearance of a placement on the grid (None if it is not
        inside the shelf by the wall clearance): a function of the shape, the cell and the yaw."""
        if not inside_workspace(self.workspace, shape, pose, self.wall_clearance_m):
            return None
        return self._kernel(shape, pose.yaw_deg).at(ix, iy)

    def _kernel(self, shape: Shape, yaw_deg: float) -> SiteKernel:
        key = (shape, yaw_deg)
        hit = self._kernels.get(key)
        if hit is None:
            offsets = kernel_offsets(shape, yaw_deg, self.workspace.voxel_m, self.placement_clearance_m)
            hit = self._kernels[key] = SiteKernel(offsets, *self.workspace.shape[:2])
        return hit

    def footprint_bits(self, shape: Shape, pose: Pose2) -> int:
        key = (shape, placement_key(shape, pose))
        hit = self._footprint_bits_cache.get(key)
        if hit is None:
            hit = self._footprint_bits_cache.put(key, mask_bits(self.footprint_cells(shape, pose)))
        return hit

    def footprint_cells(self, shape: Shape, pose: Pose2) -> np.ndarray:
        key = (shape, placement_key(shape, pose))
        hit = self._footprint_cache.get(key)
        if hit is None:
            hit = grid_footprint_mask(shape, pose, self._cells)
            self._footprint_cache.put(key, hit)
        return hit


def kernel_offsets(shape: Shape, yaw_deg: float, voxel_m: float, clearance_m: float) -> np.ndarray:
    """Cell offsets (k, 2) within `clearance_m` of a footprint centred on a cell centre."""
    reach = int(np.ceil((shape.bounding_radius_m + clearance_m) / voxel_m)) + 1
    r = np.arange(-reach, reach + 1)
    dx, dy = np.meshgrid(r, r, indexing="ij")
    inside = footprint_contains(shape, Pose2(0.0, 0.0, yaw_deg), np.stack([dx, dy], axis=-1) * voxel_m, clearance_m)
    return np.stack([dx[inside], dy[inside]], axis=1)


def offset_cells(offsets: np.ndarray, ix: int, iy: int, nx: int, ny: int) -> int:
    """The cells (ix, iy) + offsets inside an nx x ny grid as bits of the flat index ix * ny + iy."""
    k = offsets + np.array([ix, iy])
    k = k[(k[:, 0] >= 0) & (k[:, 0] < nx) & (k[:, 1] >= 0) & (k[:, 1] < ny)]  # outside is never blocked
    flat = np.zeros(nx * ny, dtype=bool)
    flat[k[:, 0] * ny + k[:, 1]] = True
    return mask_bits(flat)


class SiteKernel:
    """`offset_cells` of one set of offsets at any cell, by shifting their bits: the offsets laid
    out with the grid's row length, shifted to the cell and cut to the columns they can reach
    there. A column offset past the grid's side lands in the next or previous row, in a column
    that cut removes while the grid is wider than the offsets' span; otherwise `offset_cells`."""

    def __init__(self, offsets: np.ndarray, nx: int, ny: int) -> None:
        self._offsets, self._nx, self._ny = offsets, nx, ny
        self._reach = int(np.abs(offsets).max()) if len(offsets) else 0
        r = self._reach
        self._shifts = ny > 2 * r
        if self._shifts:
            self._bits = sum(1 << int((dx + r) * ny + dy + r) for dx, dy in offsets.tolist())
            self._columns: dict[int, int] = {}
            self._rows = (1 << (nx * ny)) - 1

    def at(self, ix: int, iy: int) -> int:
        if not self._shifts:
            return offset_cells(self._offsets, ix, iy, self._nx, self._ny)
        r, ny = self._reach, self._ny
        shift = (ix - r) * ny + iy - r
        bits = self._bits << shift if shift >= 0 else self._bits >> -shift
        return bits & self._columns_of(iy) & self._rows

    def _columns_of(self, iy: int) -> int:
        """Every row's columns iy - reach ... iy + reach inside the grid."""
        hit = self._columns.get(iy)
        if hit is None:
            lo, hi = max(0, iy - self._reach), min(self._ny, iy + self._reach + 1)
            row = ((1 << (hi - lo)) - 1) << lo
            hit = self._columns[iy] = sum(row << (i * self._ny) for i in range(self._nx))
        return hit
