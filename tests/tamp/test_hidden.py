"""Hidden-target poses HT and the reveal condition, on cases worked out by hand."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from tamp.geometry import Box, Cylinder, Pose2, footprint_contains, footprint_polygon
from tamp.hidden import RevealState, bits_from_mask, cell_boxes, footprint_offsets, possible_target_poses, reveal_band
from tamp.world import Workspace
from tests.conftest import SCENE_NAMES, first_fast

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
    assert sorted(map(tuple, np.round(ht.xy_m, 3))) == sorted(
        (x, y) for x in (0.015, 0.025, 0.035) for y in (0.015, 0.025)
    )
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
        assert not _overlaps(target, pose, problem.scene.objects, 1e-3 + 1e-6)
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
        # Left out of HT: outside the walls, a cell not unknown, or (sampled 0.2 mm short of the
        # 1 mm tolerance, so that a tie at the tolerance is no failure) in an object.
        assert not (
            inside and free[covered].all() and not _overlaps(target, Pose2(x, y, 0.0), problem.scene.objects, 0.8e-3)
        )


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


# -- HT is where the target could really stand ------------------------------------------------------


def _boundary(shape, pose: Pose2, step_m: float = 1e-4) -> np.ndarray:
    """Points along a footprint's outline, `step_m` apart."""
    if isinstance(shape, Cylinder):
        a = np.linspace(0.0, 2 * np.pi, int(2 * np.pi * shape.radius_m / step_m), endpoint=False)
        return np.column_stack([pose.x_m + shape.radius_m * np.cos(a), pose.y_m + shape.radius_m * np.sin(a)])
    poly = footprint_polygon(shape, pose)
    edges = [
        np.linspace(a, b, max(2, int(np.hypot(*(b - a)) / step_m)), endpoint=False)
        for a, b in zip(poly, np.roll(poly, -1, axis=0))
    ]
    return np.concatenate(edges)


def _overlaps(target, pose: Pose2, objects, tolerance_m: float = 1e-3) -> bool:
    """By brute force: whether the target's footprint eroded by the tolerance meets an object (an
    overlap deeper than the tolerance). Two convex footprints meet when a point of one's outline,
    sampled every 0.1 mm, lies in the other, or one holds the other's centre (or a corner)."""
    if isinstance(target, Cylinder):
        eroded = Cylinder(target.radius_m - tolerance_m, target.height_m)
    else:
        eroded = Box((target.size_m[0] - 2 * tolerance_m, target.size_m[1] - 2 * tolerance_m, target.size_m[2]))
    outline = _boundary(eroded, pose)
    for o in objects:
        if (
            footprint_contains(o.shape, o.pose, outline).any()
            or footprint_contains(o.shape, o.pose, np.array([[pose.x_m, pose.y_m]]))[0]
        ):
            return True
        corners = (
            np.array([[o.pose.x_m, o.pose.y_m]])
            if isinstance(o.shape, Cylinder)
            else footprint_polygon(o.shape, o.pose)
        )
        if footprint_contains(eroded, pose, np.vstack([corners, [[o.pose.x_m, o.pose.y_m]]])).any():
            return True
    return False


def _g_with_box_at(x_m: float):
    from tamp.world import load_scene
    from tests.conftest import ROOT

    scene = load_scene(ROOT / "configs/scenes/g.yaml")
    objects = tuple(
        dataclasses.replace(o, pose=Pose2(x_m, o.pose.y_m, o.pose.yaw_deg)) if o.id == "box" else o
        for o in scene.objects
    )
    return dataclasses.replace(scene, objects=objects)


def test_a_face_on_a_voxel_centre_plane_gives_the_same_ht_a_micrometre_either_side():
    from tamp.footprint_distance import footprint_overlap_m
    from tamp.problem import build_problem

    # g's box is 8 cm deep at x = 0.82: its back face lies on the plane of voxel centres x = 0.86.
    # The target (r 3.3 cm) centred 3 cm behind it would reach 3 mm into the box: never possible,
    # on whichever side of the plane the face lies; 5 mm either side is no tie at all.
    counts = {}
    for dx in (-5e-3, -1e-6, 0.0, 1e-6, 5e-3):
        problem = build_problem(_g_with_box_at(0.82 + dx))
        box = next(o for o in problem.scene.objects if o.id == "box")
        shape = problem.scene.target.shape
        assert all(
            footprint_overlap_m(shape, problem.hidden.pose(i), box.shape, box.pose) <= 1e-3
            for i in range(problem.hidden.n)
        )
        counts[dx] = problem.hidden.n + problem.unobservable
    assert counts[-1e-6] == counts[0.0] == counts[1e-6], counts
    # Behind the box the possible centres start 3.3 cm + 1 mm from its back face: x >= 0.894 (a
    # cell centre: 0.90), whatever the face's micrometres.
    problem = build_problem(_g_with_box_at(0.82))
    behind = problem.hidden.xy_m[np.abs(problem.hidden.xy_m[:, 1]) < 0.11 - 1e-9]
    assert behind[:, 0].min() == pytest.approx(0.90)


def test_a_3cm_target_next_to_a_bottle_never_overlaps_it_by_more_than_1mm():
    ws = Workspace((0.0, 0.0, 0.0), (0.3, 0.3, 0.2), 0.01)
    target = Cylinder(0.03, 0.1)  # a whole number of voxels: its rim passes through four cell centres
    bottle = (Cylinder(0.033, 0.2), Pose2(0.15, 0.15, 0.0))
    cells = np.stack(np.meshgrid(ws.centres(0), ws.centres(1), indexing="ij"), axis=-1)
    unknown = np.ones(ws.shape, dtype=bool)
    unknown[footprint_contains(*bottle, cells)] = False  # the bottle's cells are occupied
    voxels_only = possible_target_poses(ws, target, unknown, 5.0)
    exact = possible_target_poses(ws, target, unknown, 5.0, [bottle])
    # By hand: two discs overlap by r1 + r2 - d; at most 1 mm means d >= 6.2 cm.
    d_voxels = np.hypot(voxels_only.xy_m[:, 0] - 0.15, voxels_only.xy_m[:, 1] - 0.15)
    d_exact = np.hypot(exact.xy_m[:, 0] - 0.15, exact.xy_m[:, 1] - 0.15)
    assert d_voxels.min() < 0.062 - 1e-9  # the voxel map alone lets the disc into the bottle
    assert d_exact.min() >= 0.062 - 1e-9
    assert exact.n == int((d_voxels >= 0.062 - 1e-9).sum())  # and drops nothing else


@pytest.mark.parametrize("seed", first_fast(range(12), 2))
def test_no_pose_of_ht_overlaps_an_object_or_leaves_the_workspace(seed):
    """Random arrangements of discs and boxes in a cell whose every voxel is unknown but the
    objects', checked by brute force: no pose of HT overlaps an object by more than 1 mm, and
    every footprint lies inside the walls."""
    rng = np.random.default_rng(seed)
    ws = Workspace((0.6, -0.2, 0.9), (0.95, 0.2, 1.2), 0.01)
    objects = []
    for _ in range(int(rng.integers(1, 5))):
        shape = (
            Cylinder(float(rng.uniform(0.02, 0.05)), 0.2)
            if rng.random() < 0.5
            else Box((float(rng.uniform(0.03, 0.1)), float(rng.uniform(0.03, 0.2)), 0.22))
        )
        pose = Pose2(float(rng.uniform(0.62, 0.93)), float(rng.uniform(-0.18, 0.18)), float(rng.uniform(-90, 90)))
        objects.append(SimpleNamespace(shape=shape, pose=pose))
    target = Cylinder(0.03, 0.1) if seed % 2 else Box((0.05, 0.03, 0.1))
    cells = np.stack(np.meshgrid(ws.centres(0), ws.centres(1), indexing="ij"), axis=-1)
    unknown = np.ones(ws.shape, dtype=bool)
    for o in objects:
        unknown[footprint_contains(o.shape, o.pose, cells)] = False
    ht = possible_target_poses(ws, target, unknown, 15.0, [(o.shape, o.pose) for o in objects])
    assert ht.n > 0
    reach = max(o.shape.bounding_radius_m for o in objects) + target.bounding_radius_m
    for i in range(ht.n):
        pose = ht.pose(i)
        near = [o for o in objects if np.hypot(o.pose.x_m - pose.x_m, o.pose.y_m - pose.y_m) < reach]
        assert not (near and _overlaps(target, pose, near, 1e-3 + 1e-6)), (seed, pose)
        outline = _boundary(target, pose, 1e-3) if isinstance(target, Cylinder) else footprint_polygon(target, pose)
        assert (outline >= np.array(ws.min_m[:2]) - 1e-6).all() and (outline <= np.array(ws.max_m[:2]) + 1e-6).all(), (
            seed,
            pose,
        )
