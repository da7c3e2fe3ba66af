"""The bitset views of `tamp.reveal` against the voxel views they stand for, on every shipped scene."""

from __future__ import annotations

import numpy as np
import pytest

from tamp.geometry import canonical_pose
from tamp.problem import build_problem
from tamp.reveal import RevealModel
from tamp.world import load_scene
from tests.conftest import SCENE_NAMES


def _arrangements(problem, rng: np.random.Generator, n: int):
    """The scene's objects, then n arrangements with each object moved by up to 6 cm and turned."""
    objects = problem.objects()
    yield objects
    for _ in range(n):
        moved = []
        for shape, pose in objects:
            dx, dy = rng.uniform(-0.06, 0.06, size=2)
            moved.append((shape, canonical_pose(pose.x_m + dx, pose.y_m + dy, pose.yaw_deg + rng.uniform(0, 360))))
        keep = rng.random(len(moved)) < 0.8  # some objects out of the shelf
        yield [o for o, k in zip(moved, keep) if k]


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_bitset_views_reveal_exactly_what_voxel_views_reveal(problems, name):
    problem = problems[name]
    model = RevealModel(problem.visibility, problem.hidden)
    rng = np.random.default_rng(7)
    checked = 0
    for objects in _arrangements(problem, rng, 12):
        for r in range(len(problem.robot_poses.poses)):
            reference = problem.hidden.revealed_bits(problem.visibility.view(r, objects).visible)
            assert model.reveal_bits(r, objects) == reference
            checked += reference != 0
    assert checked > 0  # the scenes reveal something: the comparison is not of zeros alone


@pytest.mark.parametrize("name", ["b", "g", "h"])
def test_bitset_views_agree_with_voxel_views_under_the_thesis_rule_too(scene_paths, name):
    problem = build_problem(load_scene(scene_paths[name]).with_reveal_min_area(0.0))
    assert problem.hidden.thesis_rule
    model = RevealModel(problem.visibility, problem.hidden)
    checked = 0
    for objects in _arrangements(problem, np.random.default_rng(3), 6):
        for r in range(len(problem.robot_poses.poses)):
            reference = problem.hidden.revealed_bits(problem.visibility.view(r, objects).visible)
            assert model.reveal_bits(r, objects) == reference
            checked += reference != 0
    assert checked > 0


@pytest.mark.parametrize("kernel", ["compiled", "python"])
@pytest.mark.parametrize("rule", ["thesis", "robot file"])
@pytest.mark.parametrize("name", ["c", "g"])
def test_revealed_counts_are_the_counts_of_each_view(scene_paths, name, rule, kernel, monkeypatch):
    # What the search asks of every placement of one object: how many of the still-possible poses
    # the view reveals with that object's mask taken away, all placements at once.
    from tamp import reveal

    if kernel == "python":
        monkeypatch.setattr(reveal, "_compiled", None)
    scene = load_scene(scene_paths[name])
    problem = build_problem(scene.with_reveal_min_area(0.0) if rule == "thesis" else scene)
    model = RevealModel(problem.visibility, problem.hidden)
    rng = np.random.default_rng(29)
    arrangements = list(_arrangements(problem, rng, 6))
    compared = 0
    for objects in arrangements:
        for r in range(len(problem.robot_poses.poses)):
            visible = model.visible(r, objects[1:])
            masks = [model.blocked(r, s, p) for s, p in arrangements[0]] + [0]
            everything = (1 << problem.hidden.n) - 1
            among = everything if rng.random() < 0.5 else int(rng.integers(1, 2**62)) & everything
            expected = [(model.revealed(visible & ~mask) & among).bit_count() for mask in masks]
            assert model.revealed_counts(visible, masks, among).tolist() == expected
            compared += sum(expected)
    assert compared > 0


def test_the_default_rule_reveals_a_subset_of_what_one_voxel_reveals(scene_paths):
    """Needing 6 cm^2 of a pose's footprint seen never reveals more than one voxel does, and
    leaves out the poses seen by a sliver (a cell or two of their footprint)."""
    scene = load_scene(scene_paths["h"])
    detector, thesis = build_problem(scene), build_problem(scene.with_reveal_min_area(0.0))
    assert detector.hidden.n == thesis.hidden.n
    fewer = 0
    for objects in _arrangements(detector, np.random.default_rng(5), 6):
        for r in range(len(detector.robot_poses.poses)):
            visible = detector.visibility.view(r, objects).visible
            strict, loose = detector.hidden.revealed(visible), thesis.hidden.revealed(visible)
            assert not (strict & ~loose).any()
            fewer += int((loose & ~strict).sum())
    assert fewer > 0


def test_one_object_more_hides_what_its_mask_says(problems):
    problem = problems["g"]
    model = RevealModel(problem.visibility, problem.hidden)
    objects = problem.objects()
    box_shape, box_pose = objects[-1]
    without = model.visible(0, objects[:-1])
    # Adding the box to the view is removing its mask from what the others leave visible.
    assert model.revealed(without & ~model.blocked(0, box_shape, box_pose)) == model.reveal_bits(0, objects)
    assert model.reveal_bits(0, objects) != model.reveal_bits(0, objects[:-1])


@pytest.mark.parametrize("name", ["g", "i"])
def test_shadows_are_the_voxels_whose_segment_to_the_camera_crosses_the_object(problems, name):
    from tamp.visibility import segment_hits_object

    problem = problems[name]
    vis = problem.visibility
    nx, ny, nl = vis.grid_shape
    ws = problem.scene.workspace
    X, Y, Z = np.meshgrid(ws.centres(0), ws.centres(1), ws.centres(2)[:nl], indexing="ij")
    points = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    rng = np.random.default_rng(2)
    shadowed = 0
    for shape, pose in problem.objects():
        for _ in range(6):
            moved = canonical_pose(
                pose.x_m + rng.uniform(-0.08, 0.08), pose.y_m + rng.uniform(-0.08, 0.08), rng.uniform(0, 360)
            )
            for r in range(len(problem.robot_poses.poses)):
                exact = segment_hits_object(vis.camera_centre(r), points, shape, moved, ws.min_m[2]).reshape(nx, ny, nl)
                # A few layers alone first (computed for them only), then every layer.
                assert np.array_equal(vis.shadow_layers(r, shape, moved, slice(3, 9)), exact[:, :, 3:9])
                assert np.array_equal(vis.shadow(r, shape, moved), exact)
                assert np.array_equal(vis.shadow_layers(r, shape, moved, slice(nl - 2, nl + 5)), exact[:, :, nl - 2 :])
                shadowed += int(exact.sum())
    assert shadowed > 0
