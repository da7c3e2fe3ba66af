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

UNSEEABLE = 10_000
"""The count of a cell no candidate pose sees even with the shelf empty."""


def _kth_smallest(ht: HiddenPoses, cell_counts: np.ndarray, n_objects: int) -> np.ndarray:
    """(N_HT,) per pose the `min_seen_cells`-th smallest of the per-cell removal counts over its
    footprint: seeing that many cells needs at least as many objects away as its costliest one,
    so it bounds k_min from below (exactly when one cell is enough)."""
    values = cell_counts.ravel()[ht.cells]
    k = np.full(ht.n, UNSEEABLE, dtype=np.int64)
    open_ = np.ones(ht.n, dtype=bool)
    for t in range(n_objects + 1):  # counts are 0..n_objects or UNSEEABLE
        enough = np.add.reduceat((values <= t).astype(np.int32), ht.cell_start) >= ht.min_seen_cells
        k[open_ & enough] = t
        open_ &= ~enough
        if not open_.any():
            break
    return k


class RemovalBound:
    """k_min of every possible target pose, per object arrangement."""

    def __init__(self, visibility: VisibilityModel, hidden: HiddenPoses, n_poses: int, cache_entries: int) -> None:
        self.visibility, self.hidden, self.n_poses = visibility, hidden, n_poses
        self._counts = BoundedCache(cache_entries)
        self._blockers = BoundedCache(cache_entries // 50)  # about 12 kB each

    def counts(self, poses: tuple[Pose2, ...], objects: Sequence[tuple[Shape, Pose2]]) -> np.ndarray:
        """(N_HT,) k_min: the fewest objects to take away before some candidate pose sees the pose
        (`objects` are the objects at `poses`, which key the cache)."""
        hit = self._counts.get(poses)
        if hit is not None:
            return hit
        vis, ht = self.visibility, self.hidden
        band = ht.band
        best = None
        for r in range(self.n_poses):
            count = np.zeros(vis.grid_shape[:2] + (band.stop - band.start,), dtype=np.int16)
            for shape, pose in objects:
                count += self.band_blocker(r, shape, pose)
            count = np.where(vis.static_visible(r)[:, :, band], count, np.int16(UNSEEABLE)).min(axis=2)
            if ht.thesis_rule:
                # One seen cell reveals: the least count over the footprint, then over robot poses.
                best = count if best is None else np.minimum(best, count)
            else:
                k_r = _kth_smallest(ht, count, len(objects))
                best = k_r if best is None else np.minimum(best, k_r)
        k = (ht.min_over_cells(best) if ht.thesis_rule else best).astype(np.int64)
        self._counts.put(poses, k)
        return k

    def band_blocker(self, robot_pose: int, shape: Shape, pose: Pose2) -> np.ndarray:
        """1 where an object hides or fills a reveal-band voxel from a robot pose (uint8, to be counted)."""
        key = (robot_pose, shape, placement_key(shape, pose))
        hit = self._blockers.get(key)
        if hit is None:
            vis, band = self.visibility, self.hidden.band
            hit = self._blockers.put(
                key,
                (vis.shadow_layers(robot_pose, shape, pose, band) | vis.occupancy(shape, pose)[:, :, band]).astype(
                    np.uint8
                ),
            )
        return hit
