"""A grasp plan for a target seen earlier, now hidden in part, is made without the object its
visible sliver was fitted as."""

from __future__ import annotations

import dataclasses
import json

import pytest

from bridge.planner_service import view_from_request
from bridge.planning_call import actionable, plan_view
from perception.target_fit import with_target_at
from tamp.geometry import Pose2
from tests.conftest import ROOT, SAFETY_S

# Random draw 0's last planning call in the closed-loop suite (default robot file), as the
# runtime perceived the view: the target, found two views before, stands behind a bottle the
# robot placed beside it; its sliver did not register as the target and is object_6 here. The
# runtime planned the grasp with the target where it was last seen.
RECORDED = ROOT / "tests/data/random0-view9.json"
LAST_SEEN = Pose2(0.859091, 0.265529, 0.0)
BUDGET = 200


@pytest.mark.slow
@pytest.mark.xfail(reason="its plans depend on OMPL wall-clock timeouts under CI load", strict=False)
def test_the_target_s_sliver_taken_for_an_object_no_longer_blocks_its_grasp():
    scene, poses, seen, _, banned, options, workspace = view_from_request(
        json.loads(RECORDED.read_text()), str(RECORDED)
    )
    options = options.replace(time_limit_s=SAFETY_S, max_expansions=BUDGET)
    assert scene.target.pose is None
    # Both in the scene, the sliver stands inside the target: no grasp plan (the scene loader
    # refuses such a scene: "the target overlaps").
    both = dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=LAST_SEEN))
    _, stuck = plan_view(both, poses, seen, True, banned, options, workspace)
    assert not actionable(stuck, True)
    placed, parts = with_target_at(scene, LAST_SEEN)
    assert parts == ("object_6",)
    _, plan = plan_view(placed, poses, seen, True, banned, options, workspace)
    assert actionable(plan, True)
