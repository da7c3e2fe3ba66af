"""Offline planning from a ROS 2 bag (`tamp replan`): a bag written here with mcap's ROS 2
writer (clouds, odometry, and /tf or not) planned from, and the /tf tree's lookups."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge.recording import TfTree
from bridge.replan import replan
from tamp.geometry import Pose2
from tests.bridge.ros2_bag import write_bag
from tests.conftest import ROOT, first_fast

SCENE_A = ROOT / "configs/scenes/a.yaml"


@pytest.mark.parametrize("with_tf", first_fast([True, False]), ids=["tf", "odometry-only"])
def test_a_ros2_bag_is_planned_from(tmp_path, with_tf):
    from bridge.recording import Topics
    from tamp.world import load_scene

    path = tmp_path / "bag.mcap"
    truth, poses = write_bag(path, [Pose2(0.0, 0.0, 0.0), 0], with_tf)  # the scene's origin, then candidate 0
    result = replan(path, template=load_scene(SCENE_A), topics=Topics(cloud="/camera/depth/points", world_frame="map"))
    # The world model in the frame of the first cloud's base is the scene's ground truth.
    scene = result.problem.scene
    assert len(scene.objects) == len(truth.objects)
    for o in truth.objects:
        d = min(math.hypot(p.pose.x_m - o.pose.x_m, p.pose.y_m - o.pose.y_m) for p in scene.objects)
        assert d < 0.01, (o.id, d)
    # The last view stands at candidate 0: the planner plans from there.
    assert result.views == 2 and result.problem.robot_poses.start == 0
    assert result.plan.success or (result.plan.grasp and result.plan.grasp["success"])
    assert (
        any("head camera" in n for n in result.notes) != with_tf
    )  # no tf: clouds are taken in the head camera's frame


def test_tf_lookups_compose_and_invert():
    from tamp.visibility import transform_from_xyz_rpy

    class _T:  # the attributes of a decoded TFMessage
        def __init__(self, parent, child, t_ns, T):
            from bridge.recording import _quaternion

            x, y, z, w = _quaternion(T[:3, :3])
            self.header = type(
                "H", (), {"frame_id": parent, "stamp": type("S", (), {"sec": t_ns // 10**9, "nanosec": t_ns % 10**9})}
            )
            self.child_frame_id = child
            self.transform = type(
                "X",
                (),
                {
                    "translation": type("V", (), dict(zip("xyz", T[:3, 3])))(),
                    "rotation": type("Q", (), {"x": x, "y": y, "z": z, "w": w})(),
                },
            )

    A = transform_from_xyz_rpy((1.0, 2.0, 0.0), (0.0, 0.0, 90.0))
    B = transform_from_xyz_rpy((0.1, 0.0, 1.2), (0.0, 20.0, 0.0))
    A2 = transform_from_xyz_rpy((3.0, 2.0, 0.0), (0.0, 0.0, 0.0))
    tree = TfTree()
    tree.add(type("M", (), {"transforms": [_T("map", "base", 10**9, A)]}), static=False)
    tree.add(type("M", (), {"transforms": [_T("map", "base", 3 * 10**9, A2)]}), static=False)
    tree.add(type("M", (), {"transforms": [_T("base", "cam", 0, B)]}), static=True)
    assert np.allclose(tree.lookup("map", "cam", 2 * 10**9), A @ B)  # the transform in force at 2 s
    assert np.allclose(tree.lookup("map", "cam", 4 * 10**9), A2 @ B)
    assert np.allclose(tree.lookup("cam", "map", 2 * 10**9), np.linalg.inv(A @ B))
    assert tree.lookup("map", "cam", 0) is None and tree.lookup("map", "nowhere", 2 * 10**9) is None
