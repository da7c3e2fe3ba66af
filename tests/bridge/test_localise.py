"""Relocalisation and the base correction: where the base is taken to stand after a relocalised
error is driven out (the relocaliser stands in; the real one runs in the closed-loop tests)."""

from __future__ import annotations

import math

import numpy as np

from bridge.localise import Localiser, correction, offset
from perception.relocalize import Relocalization
from tamp.errors import PerceptionError
from tamp.geometry import Pose2
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import ROOT


class _Relocalizer:
    """Finds the base at `found` the first time; the second scan does not register."""

    def __init__(self, found: Pose2) -> None:
        self.found, self.calls = found, 0

    def relocalize(self, map_world, scan_base, guess: Pose2, coverage=None) -> Relocalization:
        self.calls += 1
        if self.calls > 1:
            raise PerceptionError("relocalisation: only 10% of the scan lies on the previous view (need 30%)")
        d_m, d_deg = offset(self.found, guess)
        return Relocalization(self.found, d_m, d_deg, 0.8)


def test_the_correction_drives_the_relocalised_error_out_in_odometrys_frame():
    """h trial 3 of the closed-loop benchmark: odometry has drifted 1 cm and 1 deg from the world;
    the base is found 3.2 mm and 0.37 deg off its candidate. The goal sent (in odometry's frame)
    is odometry minus that error, by hand."""
    candidate = Pose2(0.2, -0.1, 10.0)
    odometry = Pose2(candidate.x_m + 0.01, candidate.y_m, candidate.yaw_deg + 1.0)
    found = Pose2(candidate.x_m, candidate.y_m + 0.0032, candidate.yaw_deg + 0.37)
    fixed = correction(candidate, odometry, found)
    goal = fixed.goal_odom
    assert goal.x_m == odometry.x_m and abs(goal.y_m - (odometry.y_m - 0.0032)) < 1e-12
    assert abs(goal.yaw_deg - (odometry.yaw_deg - 0.37)) < 1e-12
    # Once there it stands at the candidate, not where the goal is in odometry (h trial 3: taken to
    # stand at the goal, the base stayed off by the whole correction and the palm touched a board).
    assert fixed.located == candidate
    # With no drift and no error, the goal is the candidate itself.
    assert correction(candidate, candidate, candidate).goal_odom == candidate


def test_a_relocalisation_that_fails_or_jumps_is_not_taken():
    scene = load_scene(ROOT / "configs/scenes/h.yaml")
    candidate = build_problem(scene).robot_poses.poses[0]
    middle = (np.asarray(scene.workspace.min_m) + scene.workspace.max_m) / 2
    start = np.array([middle, [5.0, 5.0, 0.0]])  # one point in the cell, one in the room
    near = Pose2(candidate.x_m, candidate.y_m + 0.0032, candidate.yaw_deg + 0.37)
    localiser = Localiser(scene.workspace, start, 0.05, 5.0, _Relocalizer(near))
    assert len(localiser.static_map) == 1  # the map is the start view's static structure
    points = np.zeros((200, 3))
    fix = localiser.locate(np.zeros((200, 3)), points, candidate)
    assert fix.pose == near and math.isclose(offset(fix.pose, candidate)[0], 0.0032)
    failed = localiser.locate(np.zeros((200, 3)), points, candidate)
    assert failed.pose is None and failed.note.startswith("relocalisation failed")
    far = Localiser(scene.workspace, start, 0.05, 5.0, _Relocalizer(Pose2(candidate.x_m + 0.2, 0.0, 0.0)))
    jump = far.locate(np.zeros((200, 3)), points, candidate)
    assert jump.pose is None and "implausible" in jump.note
