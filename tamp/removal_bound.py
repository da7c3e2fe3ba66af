"""The removal bound of the search's heuristic: for each still-possible target pose, the fewest
objects that must be taken away before some candidate robot pose reveals it (k_min), from which
objects hide or fill the reveal band's voxels. Exact under the thesis's one-cell reveal rule, a
lower bound when a pose needs several seen cells."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tamp.cache import BoundedCache
from tamp.geometry import Pose2, Shape, placement_key
from tamp.hidden import HiddenPoses
from tamp.visibility import VisibilityModel

try:  # the compiled kernel (setup.py); the numpy version below gives the same counts
    from tamp import _geometry_kernels as _compiled
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled = None

UNSEEABLE = 10_000
"""The count of a cell no candidate pose sees even with the shelf empty."""

MAX_MASK_OBJECTS = 16
"""Most objects whose subsets `mask_costs` tabulates; with more, the search leaves prerequisites out."""


def mask_costs(
    prerequisites: Sequence[float | None], weights: Sequence[float] | None = None, unit: float = 1.0
) -> tuple[np.ndarray, int]:
    """For every set of objects (index bit k: object k), a lower bound on what taking them all away
    costs: their weights (1 each: their number) plus the least prerequisite among them
    (`tamp.blockers`), then the largest over its subsets, so that a larger set never costs less
    (which the several-cells rule relies on), in whole `unit`s rounded down. Returns (2^n int32
    costs, the cost of a set no plan takes away: one with an object that never moves, None)."""
    n = len(prerequisites)
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    total = np.zeros(1)
    least = np.full(1, np.inf)  # the empty set's, replaced by 0 below
    never = np.zeros(1, dtype=bool)
    for k, d_k in enumerate(prerequisites):
        total = np.concatenate([total, total + w[k]])
        least = np.concatenate([least, np.minimum(least, 0.0 if d_k is None else d_k)])
        never = np.concatenate([never, np.ones_like(never) if d_k is None else never])
    least[0] = 0.0
    cost = total + least
    for k in range(n):
        # a set with object k costs at least the set without it
        view = cost.reshape(-1, 2, 1 << k)
        np.maximum(view[:, 1, :], view[:, 0, :], out=view[:, 1, :])
    # whole units, rounded down (a hair of float noise up), below the sentinel of the unseeable
    units = np.minimum(np.floor(cost / unit + 1e-9), UNSEEABLE - 2).astype(np.int32)
    unseen = int(units.max()) + 1
    units[never] = unseen
    return units, unseen


class RemovalBound:
    """k_min of every possible target pose, per object arrangement.

    Only the floor cells some possible pose covers matter, so the per-object masks are kept on
    those cells alone, for all robot poses in one array."""

    def __init__(self, visibility: VisibilityModel, hidden: HiddenPoses, n_poses: int, cache_entries: int) -> None:
        self.visibility, self.hidden, self.n_poses = visibility, hidden, n_poses
        self._counts = BoundedCache(cache_entries)
        self._blockers = BoundedCache(cache_entries // 50)
        self._mask_costs = BoundedCache(cache_entries // 50)
        band = hidden.band
        self._n_band = band.stop - band.start
        self._cells, self._local = np.unique(hidden.cells, return_inverse=True)  # HT's cells; each pose cell's index
        # (robot poses, HT's cells, band layers): which voxels the empty shelf shows
        self._static = np.stack(
            [visibility.static_visible(r)[:, :, band].reshape(-1, self._n_band)[self._cells] for r in range(n_poses)]
        )
        # Per pose, the m-th smallest count over its cells (m = min_seen_cells), from a histogram
        # of counts per (robot pose, pose): the first count whose cumulative number reaches m.
        self._runs = np.repeat(np.arange(hidden.n), np.diff(np.append(hidden.cell_start, len(hidden.cells))))
        self._min_seen = hidden.min_seen_cells[None, :, None]
        # the same as contiguous arrays for the compiled kernel
        self._static_bytes = np.ascontiguousarray(self._static).view(np.uint8)
        self._local_entries = np.ascontiguousarray(self._local, dtype=np.int64)
        self._cell_start = np.ascontiguousarray(hidden.cell_start, dtype=np.int64)
        self._min_seen_entries = np.ascontiguousarray(hidden.min_seen_cells, dtype=np.int64)

    def counts(
        self,
        poses: tuple[Pose2, ...],
        objects: Sequence[tuple[Shape, Pose2]],
        prerequisites: tuple[float | None, ...] | None = None,
        weights: tuple[float, ...] | None = None,
        unit: float = 1.0,
    ) -> np.ndarray:
        """(N_HT,) k_min: the fewest objects to take away before some candidate pose sees the pose
        (`objects` are the objects at `poses`, which key the cache).

        With `prerequisites` (`tamp.blockers.prerequisite_moves`, one per object), the least time
        of the manipulations instead, in whole `unit`s: each object in the way at its `weights`,
        and the prerequisites of the first of them; a set with an object that never moves is never
        taken away (UNSEEABLE)."""
        costs = None
        if prerequisites is not None:
            question = (prerequisites, weights, unit)
            tabled = self._mask_costs.get(question)
            if tabled is None:
                tabled = self._mask_costs.put(question, mask_costs(prerequisites, weights, unit))
            costs, unseen = tabled
        key = poses if costs is None else (poses, prerequisites, weights, unit)
        hit = self._counts.get(key)
        if hit is not None:
            return hit
        ht = self.hidden
        if ht.n == 0:
            return self._counts.put(key, np.zeros(0, dtype=np.int64))
        if costs is not None:
            # which objects hide or fill each voxel, as a bitmask, then the cost of taking them away
            mask = np.zeros(self._static.shape, dtype=np.int32)
            for k, (shape, pose) in enumerate(objects):
                mask |= np.left_shift(self.band_blocker(shape, pose), k, dtype=np.int32)
            count = costs[mask]
        else:
            # counts are 0..n_objects; `unseen` stands for a cell no robot pose sees with the shelf empty
            unseen = len(objects) + 1
            count = np.zeros(self._static.shape, dtype=np.int32 if _compiled or unseen >= 127 else np.int8)
            for shape, pose in objects:
                count += self.band_blocker(shape, pose)
        if _compiled is not None:
            k = np.empty(ht.n, dtype=np.int64)
            _compiled.removal_counts(
                count,
                self._static_bytes,
                self._static.shape,
                unseen,
                self._local_entries,
                self._cell_start,
                self._min_seen_entries,
                ht.thesis_rule,
                k,
            )
            k[k == unseen] = UNSEEABLE
            return self._counts.put(key, k)
        cell_count = np.where(self._static, count, count.dtype.type(unseen)).min(axis=2)  # (robot poses, cells)
        if ht.thesis_rule:
            # one seen cell reveals: the least count over robot poses and the footprint
            k = np.minimum.reduceat(cell_count.min(axis=0)[self._local], ht.cell_start).astype(np.int64)
        else:
            # per pose the min_seen_cells-th smallest count over its footprint: seeing that many
            # cells needs at least as many objects away as its costliest one, so it bounds k_min
            # from below (exactly when one cell is enough); then the least over robot poses
            n_rows = self.n_poses * ht.n
            rows = np.arange(self.n_poses)[:, None] * ht.n + self._runs[None, :]
            keys = rows * (unseen + 1) + cell_count[:, self._local]
            hist = np.bincount(keys.ravel(), minlength=n_rows * (unseen + 1)).reshape(self.n_poses, ht.n, unseen + 1)
            k = (hist.cumsum(axis=2) >= self._min_seen).argmax(axis=2).min(axis=0)
        k[k == unseen] = UNSEEABLE
        return self._counts.put(key, k)

    def band_blocker(self, shape: Shape, pose: Pose2) -> np.ndarray:
        """1 where an object hides or fills a reveal-band voxel of HT's cells, per robot pose
        (int8, to be counted; (robot poses, cells, band layers))."""
        key = (shape, placement_key(shape, pose))
        hit = self._blockers.get(key)
        if hit is None:
            vis, band = self.visibility, self.hidden.band
            occupied = vis.occupancy(shape, pose)[:, :, band]
            hit = self._blockers.put(
                key,
                np.stack(
                    [
                        (vis.shadow_layers(r, shape, pose, band) | occupied).reshape(-1, self._n_band)[self._cells]
                        for r in range(self.n_poses)
                    ]
                ).astype(np.int8),
            )
        return hit
