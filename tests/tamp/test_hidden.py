"""Hidden-target poses HT and the reveal condition, on cases worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.geometry import Box, Cylinder, Pose2, footprint_contains
from tamp.hidden import RevealState, bits_from_mask, cell_boxes, footprint_offsets, possible_target_poses, reveal_band
from tamp.world import Workspace

from tests.conftest import SCENE_NAMES

# A 5 x 4 cell floor, 3 layers of 1 cm.
WS = Workspace((0.0, 0.0, 0.0), (0.05, 0.04, 0.03), 0.01)
SMALL_CAN = Cylinder(0.015, 0.03)  # covers its cell and the 8 around it (corner offsets at 1.41 cm)


def test_small_can_covers_a_3x3_block():
    offsets = {tuple(o) for o in footprint_offsets(SMALL_CAN, 0.0, 0.01)}
    assert offsets == {(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)}


def test_all_unknown_floor_gives_every_fitting_position():
    unknown = np.ones(WS.shape, dtype=bool)
    ht = possible_target_poses(WS, SMALL_CAN, unknown, 5.0)
    # Centres need 1.5 cm to the walls: x in {1.5, 2.5, 3.5} cm, y in {1.5, 2.5} cm: 3 x 2 poses.
    assert ht.n == 6
    assert sorted(map(tuple, np.round(ht.xy_m, 3))) == sorted((x, y) for x in (0.015, 0.025, 0.035) for y in (0.015, 0.025))
    assert set(ht.yaw_deg) == {0.0}  # a cylinder has one orientation


def test_one_seen_voxel_low_down_removes_the_poses_covering_it():
    unknown = np.ones(WS.shape, dtype=bool)
    unknown[0, 0, 0] = False  # cell (0.5, 0.5) cm seen in the bottom layer
    ht = possible_target_poses(WS, SMALL_CAN, unknown, 5.0)
    # Only the pose at (1.5, 1.5) cm covers cell (0, 0).
    assert ht.n == 5
    assert (0.015, 0.015) not in set(map(tuple, np.round(ht.xy_m, 3)))


def test_reveal_needs_a_voxel_above_half_height():
    unknown = np.ones(WS.shape, dtype=bool)
    ht = possible_target_poses(WS, SMALL_CAN, unknown, 5.0)
    # Height 3 cm: half is 1.5 cm; layer centres 0.5, 1.5, 2.5 cm: only the top layer is above half.
    assert reveal_band(WS, SMALL_CAN) == slice(2, 3)
    visible = np.zeros(WS.shape, dtype=bool)
    visible[4, 3, 0:2] = True  # corner cell seen in the two lower layers: reveals nothing
    assert not ht.revealed(visible).any()
    visible[4, 3, 2] = True  # and in the top layer: reveals the poses covering cell (4, 3)
    revealed = ht.revealed(visible)
    assert {tuple(p) for p in np.round(ht.xy_m[revealed], 3)} == {(0.035, 0.025)}


def test_box_target_has_two_fold_symmetry():
    ws = Workspace((0.0, 0.0, 0.0), (0.2, 0.2, 0.05), 0.01)
    ht = possible_target_poses(ws, Box((0.06, 0.03, 0.04)), np.ones(ws.shape, dtype=bool), 5.0)
    assert sorted(set(ht.yaw_deg)) == [5.0 * k for k in range(36)]  # 0 .. 175 deg


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_hidden_poses_match_brute_force(problems, name):
    """Each HT pose, and a sample of non-HT poses, checked cell by cell against the unknown map."""
    problem = problems[name]
    ws, target, ht = problem.scene.workspace, problem.scene.target.shape, problem.hidden
    nl = ws.layers_below(target.height_m)
    free = problem.start_view.unknown[:, :, :nl].all(axis=2)
    cells = ws.cell_xy()
    in_ht = set()
    for i in range(ht.n):
        pose = ht.pose(i)
        covered = footprint_contains(target, pose, cells)
        assert covered.any() and free[covered].all()
        in_ht.add((ht.ix[i], ht.iy[i], ht.yaw_deg[i]))
    rng = np.random.default_rng(0)
    r = target.bounding_radius_m
    for _ in range(300):
        ix, iy = int(rng.integers(ws.shape[0])), int(rng.integers(ws.shape[1]))
        x, y = ws.cell_centre(ix, iy)
        if (ix, iy, 0.0) in in_ht:
            continue
        inside = ws.min_m[0] + r <= x <= ws.max_m[0] - r and ws.min_m[1] + r <= y <= ws.max_m[1] - r
        covered = footprint_contains(target, Pose2(x, y, 0.0), cells)
        assert not (inside and free[covered].all())


def test_target_is_hidden_at_the_start_in_every_shipped_scene(problems):
    for name, problem in problems.items():
        ht, t = problem.hidden, problem.scene.target.pose
        assert ht.n > 0, name
        match = (np.abs(ht.xy_m[:, 0] - t.x_m) < 1e-6) & (np.abs(ht.xy_m[:, 1] - t.y_m) < 1e-6)
        assert match.any(), f"{name}: the target's true pose is not a possible hidden pose"
        assert not ht.revealed(problem.start_view.visible).any()


def test_reveal_state_is_an_immutable_bitset():
    s = RevealState.none(10)
    mask = np.zeros(10, dtype=bool)
    mask[[1, 3, 9]] = True
    bits = bits_from_mask(mask)
    s2 = s.union(bits)
    assert (s.count, s2.count, s2.remaining) == (0, 3, 7)
    assert np.array_equal(s2.mask(), mask)
    assert s2.newly_revealed(bits_from_mask(np.ones(10, dtype=bool))) == 7
    assert hash(s2) == hash(RevealState(bits, 10)) and s2 == RevealState(bits, 10)
    assert s2.union(bits_from_mask(~mask)).complete


@pytest.mark.parametrize("seed", range(5))
def test_cell_boxes_cover_exactly_the_hidden_cells(problems, seed):
    problem = problems["h"]
    ws = problem.scene.workspace
    rng = np.random.default_rng(seed)
    # Some of h's possible target poses: ragged regions, as after a few views.
    cells = problem.hidden.cell_mask(rng.random(problem.hidden.n) < 0.3)
    boxes = cell_boxes(cells, ws, 0.12)
    covered = np.zeros(cells.shape, dtype=int)
    for box, pose in boxes:
        assert box.height_m == 0.12 and pose.yaw_deg == 0.0
        covered += footprint_contains(box, pose, ws.cell_xy())  # cell centres inside the box
    assert np.array_equal(covered, cells.astype(int))  # every hidden cell once, nothing else
    assert len(boxes) < cells.sum() / 4  # merged, not one box per cell
