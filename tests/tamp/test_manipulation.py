"""Grasp, place and push-aside models (thesis 3.4, 3.5) on hand-computed cases."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tamp.geometry import Box, Cylinder, Pose2
from tamp.manipulation import ArmGeometry, squeeze, width_across

ARM = ArmGeometry(
    shoulder_x_m=0.15,
    shoulder_y_m=0.0,
    reach_min_m=0.3,
    reach_max_m=0.85,
    spread_min_m=0.02,
    spread_max_m=0.11,
    palm_width_m=0.14,
    finger_length_m=0.07,
    finger_thickness_m=0.015,
    push_angles_deg=(10.0, 15.0),
    plate_width_m=0.14,
    yaw_step_deg=5.0,
)
ROBOT = Pose2(0.0, 0.0, 0.0)


def test_width_of_a_turned_rectangle():
    box = Box((0.04, 0.10, 0.2))
    # extent along y of an a x b rectangle turned by t: a |sin t| + b |cos t|
    for t in (0.0, 20.0, 60.0, 90.0):
        r = math.radians(t)
        assert width_across(box, t) == pytest.approx(0.04 * abs(math.sin(r)) + 0.10 * abs(math.cos(r)))


@pytest.mark.parametrize(
    "start,settles", [(20.0, 0.0), (-20.0, 0.0), (25.0, 90.0), (60.0, 90.0), (-30.0, 90.0), (130.0, 90.0), (0.0, 0.0)]
)
def test_squeeze_turns_a_box_to_the_nearest_face(start, settles):
    # The contact-quadrant rule turns the box until a face lies against the fingers: a local
    # minimum of its width 0.04 |sin t| + 0.10 |cos t|. Its maxima, at t = +-atan(0.04 / 0.10)
    # = +-21.8 deg from the wide face, separate the two basins.
    assert squeeze(Box((0.04, 0.10, 0.2)), start) % 180 == pytest.approx(settles % 180, abs=1.0)


def test_cylinders_never_turn():
    assert squeeze(Cylinder(0.03, 0.1), 37.0) == 37.0


@pytest.mark.parametrize(
    "shape,rel_yaw_deg,shift_m",
    [
        # A bottle (r 3.3 cm): fingertips 4 cm past the grasp point end 1 cm inside its far side when
        # the grasp point stops 4 + 1 - 3.3 = 1.7 cm short of its centre (1.6 cm inside the near face).
        (Cylinder(0.033, 0.22), 0.0, 0.017),
        # A box 12 cm deep: the palm (3 cm behind the grasp point) stops at its near face, within
        # 3 mm: 6 - 3 - 0.3 = 2.7 cm short. The fingertips end well inside it anyway.
        (Box((0.12, 0.05, 0.2)), 0.0, 0.027),
        # A box 2.5 cm deep: the fingertips would stop 1 cm inside only with the grasp point in front
        # of it; it stays 1.5 cm inside the near face instead: none (1.25 - 1.5 < 0).
        (Box((0.025, 0.05, 0.2)), 0.0, 0.0),
        # A box 4 cm deep turned a quarter turn is 5 cm deep: min(4 + 1 - 2.5, 2.5 - 1.5) = 1 cm.
        (Box((0.04, 0.05, 0.2)), 90.0, 0.01),
    ],
)
def test_a_grasp_stops_its_fingertips_inside_the_object(shape, rel_yaw_deg, shift_m):
    assert ARM.grasp_shift_m(shape, rel_yaw_deg) == pytest.approx(shift_m, abs=1e-9)


def test_large_box_grasps_from_the_side_only():
    box = Box((0.08, 0.22, 0.25))
    assert ARM.is_large(box) and not ARM.is_large(Cylinder(0.033, 0.22))
    front = Pose2(0.8, 0.0, 0.0)  # approach along x: the 0.22 side is across the fingers
    assert ARM.grasp(ROBOT, box, front) is None
    side = Pose2(0.8, 0.0, 90.0)  # turned: 0.08 across
    assert ARM.grasp(ROBOT, box, side) == pytest.approx(90.0)


def test_push_arc_keeps_distance_and_yaw():
    box = Box((0.08, 0.22, 0.25))
    start = Pose2(0.8, 0.0, 0.0)
    path = ARM.push_path(ROBOT, box, start, direction=1, angle_deg=15.0)
    s = ARM.shoulder_xy(ROBOT)
    rho = math.hypot(start.x_m - s[0], start.y_m - s[1])
    for p in path:
        assert math.hypot(p.x_m - s[0], p.y_m - s[1]) == pytest.approx(rho, abs=1e-5)
        assert p.yaw_deg == 0.0  # already flush with the plate: no settling turn
    end = path[-1]
    assert math.degrees(math.atan2(end.y_m - s[1], end.x_m - s[0])) == pytest.approx(15.0, abs=1e-4)
    cw = ARM.push_path(ROBOT, box, start, direction=-1, angle_deg=10.0)[-1]
    assert cw.y_m < 0 < end.y_m


def test_a_push_settles_the_object_against_the_plate_as_it_goes():
    # The box stands 10 deg off the radial plate: it settles flush (0 deg) by the end of the arc,
    # a third of the turn per 5 deg step, so its back corners never swing back all at once.
    box = Box((0.08, 0.22, 0.25))
    path = ARM.push_path(ROBOT, box, Pose2(0.8, 0.0, 10.0), direction=1, angle_deg=15.0)
    assert [p.yaw_deg for p in path] == pytest.approx([10.0 * 2 / 3, 10.0 / 3, 0.0])


def test_place_pose_turns_with_the_approach():
    # A held object at relative yaw 0, placed straight ahead and then 30 deg to the left of the shoulder.
    ahead = ARM.place_pose(ROBOT, 0.0, 0.8, 0.0)
    assert ahead.yaw_deg == 0.0
    s = ARM.shoulder_xy(ROBOT)
    x, y = s[0] + 0.6 * math.cos(math.radians(30)), s[1] + 0.6 * math.sin(math.radians(30))
    assert ARM.place_pose(ROBOT, 0.0, x, y).yaw_deg == pytest.approx(30.0)


def test_reach_limits():
    assert ARM.in_reach(ROBOT, 0.8, 0.0)
    assert not ARM.in_reach(ROBOT, 1.1, 0.0)
    assert not ARM.in_reach(ROBOT, 0.3, 0.0)
    np.testing.assert_allclose(ARM.shoulder_xy(Pose2(1.0, 2.0, 90.0)), [1.0, 2.15], atol=1e-12)


def test_the_upright_hand_is_its_height_wide_across_a_push():
    # A bottle (r 2 cm) 10 cm beside the palm's middle (the palm is 3-9 cm behind the hand's
    # centre at (0.8, 0), pointing along x): 10 - 7 - 2 = 1 cm from the flat palm (14 cm wide);
    # 10 - 2.5 - 2 = 5.5 cm from the hand rolled upright (5 cm wide).
    upright = dataclasses.replace(ARM, push_upright=True)
    bottle, at = Cylinder(0.02, 0.2), Pose2(0.74, 0.10, 0.0)
    assert ARM.push_hand_width_m == 0.14 and upright.push_hand_width_m == 0.05
    assert ARM.hand_distance_m(0.8, 0.0, 0.0, bottle, at) == pytest.approx(0.01, abs=1e-9)
    assert upright.hand_distance_m(0.8, 0.0, 0.0, bottle, at, upright=True) == pytest.approx(0.055, abs=1e-9)


@pytest.mark.parametrize("upright", [False, True])
@pytest.mark.parametrize(
    "shape",
    [Box((0.22, 0.12, 0.2)), Cylinder(0.07, 0.2), Box((0.14, 0.14, 0.2))],
    ids=["wide box", "wide bottle", "square box"],
)
def test_a_push_starts_the_gap_clear_of_the_object_and_no_farther(shape, upright):
    # Checked against the hand's own distance (hand_distance_m): at the start the hand is at
    # least the gap from the object, and a turn of a tenth of a millimetre back towards it is not.
    arm = dataclasses.replace(ARM, push_upright=upright)
    sx, sy = arm.shoulder_xy(ROBOT)
    for direction in (1, -1):
        for yaw in (0.0, 20.0, 45.0):
            pose = Pose2(0.75, 0.05 * direction, yaw)
            x, y, _ = arm.push_contact(ROBOT, shape, pose, direction)
            rho = math.hypot(pose.x_m - sx, pose.y_m - sy)
            a = math.atan2(y - sy, x - sx)
            assert math.hypot(x - sx, y - sy) == pytest.approx(rho, abs=1e-12)  # on the object's arc
            gap = arm.hand_distance_m(x, y, a, shape, pose, upright)
            assert gap >= 0.01 - 1e-9
            back = a + direction * 1e-4 / rho
            closer = arm.hand_distance_m(
                sx + rho * math.cos(back), sy + rho * math.sin(back), back, shape, pose, upright
            )
            assert closer < 0.01


@pytest.mark.parametrize(
    ("gap_m", "holds"),
    [
        # A 4 cm bottle straight ahead, its back `gap_m` from the back board at x = 1.0. The default
        # fingertips reach 4 cm past the grasp point and keep 5 mm clearance + 5 mm slack from the
        # board, so the grasp point may go no deeper than x = 0.95; it must stay 1.5 cm inside the
        # bottle's near face (x - 0.02), so the bottle's centre may be at most 0.955.
        (0.025, True),  # centre 0.955: stopped 5 mm short, 1.5 cm inside the near face
        (0.024, False),  # centre 0.956: 6 mm short, 1.4 cm inside
        (0.005, False),  # against the board: the fingers would close in front of it
        (0.10, True),  # far from the board: not stopped at all
    ],
)
def test_a_small_object_against_the_back_board_is_not_graspable(gap_m, holds):
    bottle = Cylinder(0.02, 0.15)
    x = 1.0 - gap_m - 0.02
    assert ARM.holds_before_back(ROBOT, bottle, Pose2(x, ARM.shoulder_y_m, 0.0), 1.0, 0.005) is holds
