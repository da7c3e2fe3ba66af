"""Where the runtime looks from when the search has nothing left but the target is not in view."""

from __future__ import annotations

from bridge.look import next_view
from tamp.geometry import Pose2

# The thesis's three candidates 14 cm apart and two 0.49 m out beside the cell (side first right, then left).
POSES = (
    Pose2(0.0, 0.14, 352.0),
    Pose2(0.0, 0.0, 2.0),
    Pose2(0.0, -0.14, 12.0),
    Pose2(0.0, -0.49, 34.0),
    Pose2(0.0, 0.49, 330.0),
)


def test_the_nearest_candidate_not_looked_from_is_next_ties_to_the_lower_index():
    # From the middle both neighbours are 0.14 m away: pose 0 first, then 2, then the side ones.
    assert next_view(POSES, 1, frozenset({1})) == 0
    assert next_view(POSES, 0, frozenset({0, 1})) == 2
    assert next_view(POSES, 2, frozenset({0, 1, 2})) == 3  # 0.35 m against 0.63 m
    assert next_view(POSES, 3, frozenset({0, 1, 2, 3})) == 4


def test_no_candidate_is_left_once_every_one_has_looked():
    assert next_view(POSES, 4, frozenset(range(5))) is None
    assert next_view(POSES[:1], 0, frozenset()) is None  # the only candidate is where the robot stands
