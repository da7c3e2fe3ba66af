"""The cell from the start view at floor heights the fixed head camera does not frame whole.

The camera (1.30 m up, pitched 17 degrees down, 45 degrees of vertical field) sees every board of
a cell whose floor is at 0.85-1.0 m. Lower, the floor board's front edge leaves the image (the top
board's front face, in the same plane, gives the bound down to 0.6 m) and below that the floor
itself; higher, the top board does. What a view cannot show is taken from the scene file's cell and named,
so a run warns and goes on; whatever the view does show is still measured. The fallback cell here
is the true one moved by 7 mm, so each bound's source is visible in its value.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception.tracker import WorldTracker
from perception.workspace import WorkspacePrior, estimate_cell, prior_warning
from tamp.errors import PerceptionError
from tamp.geometry import Box, Cylinder, Pose2, Prism
from tamp.problem import build_problem
from tamp.world import SceneObject, Target, Workspace, load_scene
from tests.conftest import ROOT, head_view

SHIFT_M = 0.007
BOUNDS = {  # name in from_prior -> (min or max, axis)
    "shelf floor (upward surfaces in the lower half)": ("min", 2),
    "right wall": ("min", 1),
    "left wall": ("max", 1),
    "back wall": ("max", 0),
    "front edge of the floor board": ("min", 0),
    "top board's front edge": ("max", 2),
}


def _at_floor(floor_z_m: float):
    """Scene a with its cell (and so its objects) raised or lowered to a floor at `floor_z_m`."""
    scene = load_scene(ROOT / "configs" / "scenes" / "a.yaml")
    ws = scene.workspace
    dz = floor_z_m - ws.min_m[2]
    moved = Workspace((ws.min_m[0], ws.min_m[1], floor_z_m), (ws.max_m[0], ws.max_m[1], ws.max_m[2] + dz), ws.voxel_m)
    return dataclasses.replace(scene, workspace=moved)


def _shifted(ws: Workspace) -> Workspace:
    return Workspace(tuple(v + SHIFT_M for v in ws.min_m), tuple(v + SHIFT_M for v in ws.max_m), ws.voxel_m)


@pytest.mark.parametrize(
    ("floor_z_m", "unseen"),
    [
        (0.93, set()),
        (0.8, set()),  # the floor's front edge out of view: the top board's front face is in its plane
        (0.6, set()),
        (0.5, {"shelf floor (upward surfaces in the lower half)"}),  # object tops only, each an object wide
        (1.2, {"top board's front edge"}),
    ],
)
def test_bounds_out_of_view_come_from_the_file_and_the_rest_are_measured(floor_z_m, unseen):
    truth = _at_floor(floor_z_m)
    frame, T, _ = head_view(truth, Pose2(0.0, 0.0, 0.0))
    points, _, _ = frame.world_points(T)
    prior = WorkspacePrior.around(truth.workspace, 0.08)
    cell = estimate_cell(points, T[:3, 3], prior, 0.01, _shifted(truth.workspace))
    assert set(cell.from_prior) == unseen
    for name, (side, axis) in BOUNDS.items():
        found = getattr(cell.workspace, f"{side}_m")[axis]
        true = getattr(truth.workspace, f"{side}_m")[axis]
        if name in cell.from_prior:
            assert found == pytest.approx(true + SHIFT_M)
        else:
            assert abs(found - true) < 0.01, name
    if unseen:
        # Without the file's cell the view alone is one clear error naming the board it misses.
        with pytest.raises(PerceptionError, match="workspace:"):
            estimate_cell(points, T[:3, 3], prior, 0.01)


@pytest.mark.parametrize("floor_z_m", [0.5, 1.2])
def test_the_run_starts_on_a_cell_with_a_board_out_of_view(floor_z_m):
    truth = _at_floor(floor_z_m)
    frame, T, template = head_view(truth, Pose2(0.0, 0.0, 0.0))
    tracker = WorldTracker(template, 0, 0.08)
    obs, scene, _, _ = tracker.perceive(frame.points, frame.rgb, T)
    assert obs.cell_from_prior  # named, for the runtime's warning:
    warning = prior_warning(obs.cell_from_prior)
    assert "\n" not in warning and all(name in warning for name in obs.cell_from_prior)
    assert np.abs(np.subtract(tracker.workspace.min_m, truth.workspace.min_m)).max() < 0.01
    assert np.abs(np.subtract(tracker.workspace.max_m, truth.workspace.max_m)).max() < 0.01
    if floor_z_m > 1.0:
        assert len(scene.objects) == len(truth.objects)
    # At 0.5 m the camera looks down on the objects' tops from 0.8 m above (the head has no tilt
    # joint): the cell is known, its objects only in part.


def test_the_top_of_a_box_half_as_wide_as_the_opening_is_not_the_floor():
    # Random draw 36 (seed 0): a 36 cm wide, 30 cm deep cell with its floor at 0.896 m and a
    # 20 cm wide, 11.8 cm tall box 1.3 cm behind the front edge. From the start pose the box's
    # top shows more upward points than the floor, which the view sees between the objects over
    # 17 of the 36 centimetres across (but 29 of the 30 in depth). Taken as the floor, the top
    # put every bound 118 mm off and the box out of the world model.
    a = load_scene(ROOT / "configs" / "scenes" / "a.yaml")
    cell = Workspace((0.635, -0.18, 0.896), (0.935, 0.18, 1.256), a.workspace.voxel_m)
    prism = Prism(0.187, ((0.0646, 0.016), (0.0601, 0.025), (-0.0091, 0.054), (-0.0642, -0.0171), (0.0018, -0.0545)))
    objects = (
        SceneObject("bottle_1", Cylinder(0.0266, 0.215), Pose2(0.7918, -0.099, 0.0)),
        SceneObject("box_2", Box((0.078, 0.199, 0.118)), Pose2(0.6872, 0.0582, 5.0)),
        SceneObject("prism_3", prism, Pose2(0.8391, 0.0274, 295.0)),
        SceneObject("bottle_4", Cylinder(0.0338, 0.165), Pose2(0.6824, -0.1309, 0.0)),
    )
    target = Target(Box((0.041, 0.041, 0.137)), Pose2(0.88, -0.115, 75.0))
    truth = dataclasses.replace(a, workspace=cell, objects=objects, target=target)
    frame, T, _ = head_view(truth, build_problem(truth).robot_poses.poses[1])
    points, _, _ = frame.world_points(T)
    found = estimate_cell(points, T[:3, 3], WorkspacePrior.around(cell, 0.08), 0.01).workspace
    assert np.abs(np.subtract(found.min_m, cell.min_m)).max() < 0.005
    assert np.abs(np.subtract(found.max_m, cell.max_m)).max() < 0.005
