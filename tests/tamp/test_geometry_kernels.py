"""The plain-float geometry kernels against their numpy references (tests/tamp/reference_geometry.py)
and against cases worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tamp import footprint_distance as fd
from tamp.geometry import Box, Cylinder, Pose2, Prism, footprint_polygon, footprint_vertices
from tamp.manipulation import depth_along, width_across
from tests.tamp import reference_geometry as ref

SHAPES = [
    Cylinder(0.033, 0.22),
    Box((0.08, 0.22, 0.25)),
    Box((0.05, 0.05, 0.1)),
    Prism(0.2, ((-0.05, -0.08), (0.04, -0.075), (0.055, 0.0), (0.035, 0.085), (-0.045, 0.07))),
]


def _pose(rng: np.random.Generator) -> Pose2:
    return Pose2(float(rng.uniform(0.6, 1.0)), float(rng.uniform(-0.25, 0.25)), float(rng.uniform(0, 360)))


def test_footprint_distance_agrees_with_the_numpy_reference():
    rng = np.random.default_rng(3)
    touching = 0
    for _ in range(3000):
        a, b = SHAPES[rng.integers(len(SHAPES))], SHAPES[rng.integers(len(SHAPES))]
        pa, pb = _pose(rng), _pose(rng)
        d = fd.footprint_distance(a, pa, b, pb)
        assert d == pytest.approx(ref.footprint_distance(a, pa, b, pb), abs=1e-12)
        touching += d == 0.0
    assert 0 < touching < 3000  # both overlapping and apart pairs were drawn


def test_the_compiled_closer_than_answers_as_its_python_version():
    from tamp._geometry_kernels import polygons_closer_than

    rng = np.random.default_rng(17)
    close = 0
    for _ in range(3000):
        a, b = SHAPES[1 + rng.integers(len(SHAPES) - 1)], SHAPES[1 + rng.integers(len(SHAPES) - 1)]
        pa, pb = list(footprint_vertices(a, _pose(rng))), list(footprint_vertices(b, _pose(rng)))
        d = fd.convex_polygon_distance(pa, pb)
        for gap in (0.0, 1e-4, 0.02, d, float(np.nextafter(d, 1.0)), float(np.nextafter(d, -1.0)), 2 * d + 1e-3):
            expected = fd.polygons_closer_than_py(pa, pb, gap)
            assert polygons_closer_than(pa, pb, gap) == expected == (d < gap), (pa, pb, gap)
            close += expected
    assert close > 1000


def test_closer_than_answers_as_the_distance_does_even_at_ties():
    rng = np.random.default_rng(7)
    close = 0
    for _ in range(2000):
        a, b = SHAPES[rng.integers(len(SHAPES))], SHAPES[rng.integers(len(SHAPES))]
        pa, pb = _pose(rng), _pose(rng)
        d = fd.footprint_distance(a, pa, b, pb)
        # Gaps around the distance, the distance itself (a tie) and its neighbouring floats.
        for gap in (0.0, 0.02, 0.1, d, np.nextafter(d, 1.0), np.nextafter(d, -1.0), d * 0.5, d * 2 + 1e-3):
            assert fd.footprints_closer_than(a, pa, b, pb, float(gap)) == (d < gap), (a, pa, b, pb, gap)
            close += d < gap
    assert close > 1000


def test_hand_computed_distances():
    box = Box((0.1, 0.1, 0.1))
    assert fd.footprint_distance(box, Pose2(0.0, 0.0), box, Pose2(0.3, 0.0)) == pytest.approx(0.2)
    # Corner to corner along the diagonal: 0.3 sqrt(2) between centres less two half-diagonals.
    assert fd.footprint_distance(box, Pose2(0.0, 0.0), box, Pose2(0.3, 0.3)) == pytest.approx(0.2 * math.sqrt(2))
    assert fd.footprint_distance(Cylinder(0.05, 0.1), Pose2(0.2, 0.0), box, Pose2(0.0, 0.0)) == pytest.approx(0.1)
    assert fd.footprint_distance(Cylinder(0.05, 0.1), Pose2(0.02, 0.0), box, Pose2(0.0, 0.0)) == 0.0


def test_the_compiled_kernels_are_built():
    # `pip install` builds them (setup.py); without them the planner runs its Python kernels, slower.
    from tamp import _geometry_kernels

    assert {"polygon_unions", "polygons_closer_than", "corridor_cells_at"} <= set(dir(_geometry_kernels))


@pytest.mark.parametrize("kernel", ["compiled", "python"])
def test_polygon_containment_equals_the_edge_by_edge_reference(kernel, monkeypatch):
    from tamp import geometry
    from tamp.geometry import polygon_contains

    if kernel == "python":
        monkeypatch.setattr(geometry, "_compiled", None)
    rng = np.random.default_rng(13)
    inside = 0
    for _ in range(500):
        shape = SHAPES[1 + rng.integers(len(SHAPES) - 1)]
        poly = footprint_polygon(shape, _pose(rng))
        xy = rng.uniform((0.5, -0.35), (1.1, 0.35), (int(rng.integers(1, 6)), int(rng.integers(1, 40)), 2))
        xy[0, 0] = poly[0]  # a vertex, and a point on an edge: where the tolerance decides
        xy[-1, -1] = (poly[1] + poly[2]) / 2
        for margin in (0.0, 0.01, -0.003):
            got = polygon_contains(poly, xy, margin)
            assert got.shape == xy.shape[:-1]
            assert np.array_equal(got, ref.polygon_contains(poly, xy, margin))
            inside += int(got.sum())
    assert inside > 0


@pytest.mark.parametrize("shape", SHAPES[1:], ids=["box", "square", "prism"])
def test_vertices_extents_agree_with_the_numpy_reference(shape):
    rng = np.random.default_rng(5)
    for _ in range(200):
        pose = _pose(rng)
        assert np.allclose(np.array(footprint_vertices(shape, pose)), footprint_polygon(shape, pose), atol=1e-15)
        rel = float(rng.uniform(-180, 180))
        assert width_across(shape, rel) == pytest.approx(ref.width_across(shape, rel), abs=1e-15)
        assert depth_along(shape, rel) == pytest.approx(ref.depth_along(shape, rel), abs=1e-15)


@pytest.mark.parametrize("shape", SHAPES, ids=["cylinder", "box", "square", "prism"])
def test_windowed_grid_masks_equal_the_whole_grid(shape):
    from tamp.geometry import (
        footprint_contains,
        grid_footprint_mask,
        grid_polygon_mask,
        grid_polygon_unions,
        grid_polygons_mask,
        polygon_contains,
    )
    from tamp.world import Workspace

    cells = Workspace((0.635, -0.275, 0.93), (0.985, 0.275, 1.27), 0.01).cell_xy()
    rng = np.random.default_rng(11)
    covered = 0
    for k in range(150):
        # Every third pose on voxel-centre planes, where ties decide.
        pose = (
            _pose(rng)
            if k % 3
            else Pose2(
                0.64 + 0.01 * int(rng.integers(35)), -0.27 + 0.01 * int(rng.integers(55)), 90.0 * int(rng.integers(4))
            )
        )
        for margin in (0.0, 0.005, 0.025):
            full = footprint_contains(shape, pose, cells, margin_m=margin)
            assert np.array_equal(grid_footprint_mask(shape, pose, cells, margin), full)
            covered += int(full.sum())
        poly = footprint_polygon(shape, pose)
        assert np.array_equal(grid_polygon_mask(poly, cells), polygon_contains(poly, cells))
        shifted = footprint_polygon(shape, Pose2(pose.x_m + 0.05, pose.y_m - 0.03, pose.yaw_deg + 10))
        union = polygon_contains(poly, cells) | polygon_contains(shifted, cells)
        assert np.array_equal(grid_polygons_mask([poly, shifted], cells), union)
        # Groups of the polygons from one evaluation: each as if rasterised on its own.
        far = footprint_polygon(shape, Pose2(pose.x_m - 0.2, pose.y_m + 0.1, pose.yaw_deg))
        alone, pair, first = grid_polygon_unions([poly, shifted, far], [[2], [0, 1], [0]], cells)
        assert np.array_equal(alone, polygon_contains(far, cells))
        assert np.array_equal(pair, union)
        assert np.array_equal(first, polygon_contains(poly, cells))
    assert covered > 0


@pytest.mark.parametrize("shape", SHAPES, ids=["cylinder", "box", "square", "prism"])
def test_compiled_shadows_equal_the_numpy_shadows(shape, monkeypatch):
    from tamp import visibility
    from tamp.problem import visibility_model
    from tamp.world import load_scene, robot_pose_candidates
    from tests.conftest import SCENES

    scene = load_scene(SCENES[0])
    poses = robot_pose_candidates(scene.workspace, scene.objects, 3, scene.robot.planning.d_wr_m)
    rng = np.random.default_rng(19)
    cases = [(int(rng.integers(3)), _pose(rng)) for _ in range(60)]
    # Poses on voxel-centre planes too, where a segment grazes a face.
    cases += [
        (r, Pose2(0.645 + 0.01 * int(rng.integers(30)), -0.2 + 0.01 * int(rng.integers(40)), 90.0)) for r in range(3)
    ]

    def shadows() -> list[np.ndarray]:
        vis = visibility_model(scene, poses, n_layers=scene.workspace.shape[2])
        whole = [vis.shadow(r, shape, pose) for r, pose in cases]
        return whole + [vis.shadow_layers(r, shape, pose, slice(3, 9)) for r, pose in cases]

    compiled = shadows()
    monkeypatch.setattr(visibility, "_compiled", None)
    numpy_made = shadows()
    assert all(np.array_equal(a, b) for a, b in zip(compiled, numpy_made))
    assert sum(int(a.sum()) for a in compiled) > 0


@pytest.mark.parametrize("name", ["a", "f", "i"])
def test_compiled_corridor_cells_equal_the_polygon_reference(name, scene_paths):
    # Every corridor of many random placements from every robot pose: grasps and pushes, bands
    # past a shallow object's far side, palms, corridors across a board.
    from tamp.corridor_reach import BOARD_TOLERANCE_M, mask_bits
    from tamp.corridor_span import CorridorKernel, corridor_masks, corridor_polygons, corridor_span
    from tamp.manipulation import ArmGeometry
    from tamp.problem import build_problem
    from tamp.world import load_scene

    scene = load_scene(scene_paths[name])
    arm, ws = ArmGeometry.from_spec(scene.robot), scene.workspace
    cells = ws.cell_xy()
    shapes = [o.shape for o in scene.objects] + [
        scene.target.shape,
        Cylinder(0.015, 0.1),
        Box((0.03, 0.03, 0.1)),
        SHAPES[3],
    ]
    rng = np.random.default_rng(5)
    seen = {"crossing": 0, "bands": 0, "palm": 0}
    robots = build_problem(scene).robot_poses.poses
    kernel = CorridorKernel(arm, ws, 0.005, BOARD_TOLERANCE_M)
    for _ in range(200):
        shape = shapes[rng.integers(len(shapes))]
        pose = Pose2(*(float(v) for v in rng.uniform((ws.min_m[0], ws.min_m[1], 0), (ws.max_m[0], ws.max_m[1], 360))))
        for robot in robots:
            for grasping in (True, False):
                span = corridor_span(arm, ws, 0.005, robot, shape, pose, grasping)
                masks = corridor_masks(span, ws, BOARD_TOLERANCE_M, cells)
                expected = tuple(None if m is None else mask_bits(m) for m in masks)
                assert kernel.bits(arm.shoulder(robot), shape, pose, grasping, cells) == expected
                polys, near = corridor_polygons(span)
                seen["crossing"] += expected[0] is None
                seen["bands"] += span.far_m > span.far_side_m
                seen["palm"] += len(near) == 2
    assert all(n > 0 for n in seen.values()), seen


def test_site_kernels_shifted_equal_their_offsets_placed_cell_by_cell():
    from tamp.placement_grid import SiteKernel, kernel_offsets, offset_cells

    rng = np.random.default_rng(2)
    for nx, ny in [(35, 55), (20, 30), (12, 14), (40, 9)]:  # the last two narrower than the kernels
        for shape in SHAPES:
            for yaw in (0.0, 30.0, 90.0, 137.0):
                offsets = kernel_offsets(shape, yaw, 0.01, 0.01)
                kernel = SiteKernel(offsets, nx, ny)
                for _ in range(40):
                    ix, iy = int(rng.integers(-3, nx + 3)), int(rng.integers(-3, ny + 3))
                    assert kernel.at(ix, iy) == offset_cells(offsets, ix, iy, nx, ny), (nx, ny, shape, yaw, ix, iy)


def test_inside_the_workspace_by_vertices_near_and_far_from_the_boards(scene_paths):
    from tamp.world import inside_workspace, load_scene

    ws = load_scene(scene_paths["a"]).workspace
    rng = np.random.default_rng(8)
    answers = set()
    for _ in range(3000):
        shape = SHAPES[1 + rng.integers(len(SHAPES) - 1)]
        pose = Pose2(*(float(v) for v in rng.uniform((ws.min_m[0], ws.min_m[1], 0), (ws.max_m[0], ws.max_m[1], 360))))
        margin = float(rng.choice([0.0, 0.01]))
        xs, ys = zip(*footprint_vertices(shape, pose))
        expected = (
            ws.min_m[0] + margin <= min(xs)
            and ws.min_m[1] + margin <= min(ys)
            and max(xs) <= ws.max_m[0] - margin
            and max(ys) <= ws.max_m[1] - margin
        )
        assert inside_workspace(ws, shape, pose, margin) == expected
        answers.add(expected)
    assert answers == {True, False}
