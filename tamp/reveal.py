"""Which possible target poses a view reveals, as bitsets, from per-object masks cached once.

The search asks "what does robot pose r reveal with these objects in the shelf" for every
candidate placement of every object at every node: tens of thousands of views. A pose is
revealed when enough floor cells of its footprint have a seen voxel of the reveal band
(`tamp.hidden`), and a voxel is seen when the static view has it and no object shadows or fills
it. So only the band's layers matter, and each object's contribution (shadow or occupancy in the
band) is a fixed mask of its (robot pose, shape, pose). Here those masks are Python integers (bit `l * n_cells + c` is
band layer l of floor cell c), so a view is a few big-integer operations, and moving one object
changes one operand. `HiddenPoses.revealed_bits(VisibilityModel.view(...).visible)` is the
reference it must agree with bit for bit (tests/tamp/test_reveal.py).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tamp.cache import BoundedCache
from tamp.geometry import Pose2, Shape, placement_key
from tamp.hidden import HiddenPoses, RevealState, bits_from_mask
from tamp.visibility import VisibilityModel

try:  # the compiled kernel (setup.py); the Python version below gives the same counts
    from tamp import _geometry_kernels as _compiled
except ImportError:  # pragma: no cover - a build without a C compiler
    _compiled = None


def _bits(mask: np.ndarray) -> int:
    """A (n_cells, n_band) bool array as an int, layer-major: bit l * n_cells + c."""
    return bits_from_mask(np.ascontiguousarray(mask.T).ravel())


class RevealModel:
    """Views reduced to the reveal band, as integer bitsets over band voxels and over HT."""

    def __init__(self, visibility: VisibilityModel, hidden: HiddenPoses, cache_entries: int = 20000) -> None:
        self.visibility = visibility
        self.hidden = hidden
        nx, ny = visibility.grid_shape[:2]
        self.n_cells = nx * ny
        band = hidden.band
        self.n_band = max(0, min(band.stop, visibility.n_layers) - band.start)
        self._band = slice(band.start, band.start + self.n_band)
        self._cell_mask = (1 << self.n_cells) - 1
        self._n_bytes = (self.n_cells + 7) // 8
        self._static = tuple(
            _bits(visibility.static_visible(r)[:, :, self._band].reshape(self.n_cells, self.n_band))
            for r in range(len(visibility.robot_poses))
        )
        self._blocked = BoundedCache(cache_entries)
        self._filled_bits = BoundedCache(cache_entries)

    def blocked(self, robot_pose: int, shape: Shape, pose: Pose2) -> int:
        """Band voxels an object hides from a robot pose or fills."""
        key = (robot_pose, shape, placement_key(shape, pose))
        hit = self._blocked.get(key)
        if hit is None:
            shadow = self.visibility.shadow_layers(robot_pose, shape, pose, self._band)
            hit = self._blocked.put(key, _bits(shadow.reshape(self.n_cells, self.n_band)) | self._filled(shape, pose))
        return hit

    def _filled(self, shape: Shape, pose: Pose2) -> int:
        """Band voxels inside the object (`VisibilityModel.occupancy` over the band), as bits."""
        key = (shape, placement_key(shape, pose))
        hit = self._filled_bits.get(key)
        if hit is None:
            below = min(self.visibility.workspace.layers_below(shape.height_m), self.visibility.n_layers)
            layers = max(0, min(self.n_band, below - self._band.start))
            cols = bits_from_mask(self.visibility.columns(shape, pose).ravel()) if layers else 0
            hit = self._filled_bits.put(key, sum(cols << (layer * self.n_cells) for layer in range(layers)))
        return hit

    def visible(self, robot_pose: int, objects: Sequence[tuple[Shape, Pose2]]) -> int:
        """Band voxels seen from a robot pose with these objects in the shelf."""
        blocked = 0
        for shape, pose in objects:
            blocked |= self.blocked(robot_pose, shape, pose)
        return self._static[robot_pose] & ~blocked

    def revealed(self, visible: int) -> int:
        """HT poses (bit i is pose i) that the seen band voxels `visible` reveal."""
        if self.hidden.n == 0 or self.n_band == 0:
            return 0
        seen, m, n = 0, self._cell_mask, self.n_cells
        for layer in range(self.n_band):
            seen |= (visible >> (layer * n)) & m
        if not seen:
            return 0
        cells = np.unpackbits(
            np.frombuffer(seen.to_bytes(self._n_bytes, "little"), dtype=np.uint8), count=n, bitorder="little"
        ).view(bool)
        return bits_from_mask(self.hidden.revealed_by_cells(cells))

    def revealed_counts(self, visible: int, blocked: Sequence[int], among: int) -> np.ndarray:
        """For each mask of `blocked`, how many HT poses of the bitset `among` the seen band voxels
        `visible & ~mask` reveal: `(revealed(visible & ~mask) & among).bit_count()` for all masks
        in one pass, as the search asks it of every placement of one object."""
        out = np.zeros(len(blocked), dtype=np.int64)
        if not among or not blocked or self.n_band == 0:
            return out
        poses = self.hidden.subset(RevealState(among, self.hidden.n).mask())
        if _compiled is not None and len(poses.cells):
            n_bytes = (self.n_cells * self.n_band + 7) // 8
            _compiled.revealed_counts(
                visible.to_bytes(n_bytes, "little"),
                [mask.to_bytes(n_bytes, "little") for mask in blocked],
                self.n_cells,
                self.n_band,
                np.ascontiguousarray(poses.cells, dtype=np.int64),
                np.ascontiguousarray(poses.cell_start, dtype=np.int64),
                np.ascontiguousarray(poses.min_seen_cells, dtype=np.int64),
                out,
            )
            return out
        m, n = self._cell_mask, self.n_cells
        rows = []
        for mask in blocked:
            v = visible & ~mask
            seen = 0
            for layer in range(self.n_band):
                seen |= (v >> (layer * n)) & m
            rows.append(seen.to_bytes(self._n_bytes, "little"))
        raw = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(len(blocked), self._n_bytes)
        cells = np.unpackbits(raw, axis=1, count=n, bitorder="little")
        counts = np.add.reduceat(cells[:, poses.cells], poses.cell_start, axis=1, dtype=np.int32)
        return (counts >= poses.min_seen_cells).sum(axis=1)

    def reveal_bits(self, robot_pose: int, objects: Sequence[tuple[Shape, Pose2]]) -> int:
        """HT poses seen from a robot pose with these objects: `revealed(visible(...))`."""
        return self.revealed(self.visible(robot_pose, objects))
