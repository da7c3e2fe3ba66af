"""The runtime's base correction: where it believes the base stands after driving a relocalised
error out (the relocaliser and the driver stand in; the real ones run in the closed-loop tests)."""

from __future__ import annotations

import math

import numpy as np
import zenoh

from bridge.config import free_port, loopback
from bridge.runtime import Runtime, RuntimeOptions, _Look
from bridge.schema import Keys
from perception.relocalize import Relocalization
from tamp.errors import PerceptionError
from tamp.geometry import Pose2
from tamp.problem import build_problem
from tamp.world import load_scene
from tests.conftest import BUDGET, ROOT, SAFETY_S


class _Relocalizer:
    """Finds the base `found` off odometry the first time; the second scan does not register."""

    def __init__(self, found: Pose2) -> None:
        self.found, self.calls = found, 0

    def relocalize(self, map_world, scan_base, guess: Pose2) -> Relocalization:
        self.calls += 1
        if self.calls > 1:
            raise PerceptionError("relocalisation: only 10% of the scan lies on the previous view (need 30%)")
        dyaw = abs((self.found.yaw_deg - guess.yaw_deg + 180) % 360 - 180)
        return Relocalization(self.found, math.hypot(self.found.x_m - guess.x_m, self.found.y_m - guess.y_m), dyaw, 0.8)


def test_after_a_correction_whose_check_fails_the_base_is_taken_to_stand_at_its_candidate():
    """h trial 3 of the closed-loop benchmark: the corrected base was taken to stand where the correction's goal
    was in odometry, off the candidate by the whole correction (3 mm, 0.37 deg); with the check
    after it failing, that error stayed and the palm touched a board."""
    scene = load_scene(ROOT / "configs/scenes/h.yaml")
    poses = build_problem(scene).robot_poses
    candidate = poses.poses[0]
    # Odometry has drifted: it says the robot is 1 cm and 1 degree from where the world says.
    odometry = Pose2(candidate.x_m + 0.01, candidate.y_m, candidate.yaw_deg + 1.0)
    found = Pose2(candidate.x_m, candidate.y_m + 0.0032, candidate.yaw_deg + 0.37)
    sent: list[dict] = []
    with zenoh.open(loopback(listen_port=free_port())) as session:
        runtime = Runtime(session, Keys(), scene, RuntimeOptions(time_limit_s=SAFETY_S, max_expansions=BUDGET))
        try:
            runtime.workspace, runtime.poses, runtime.current = scene.workspace, poses, 0
            runtime.believed, runtime.located = odometry, candidate
            runtime._static_map = np.zeros((0, 3))
            runtime.relocalizer = _Relocalizer(found)
            runtime.client.command = lambda key, body, timeout_s=None: sent.append(body) or {"ok": True}
            look = _Look(
                0,
                candidate,
                None,
                None,
                np.zeros((200, 3)),
                np.zeros((200, 3)),
                np.zeros((1, 200, 3)),
                np.eye(4),
                np.zeros((1, 200, 3)),
            )
            runtime._observe = lambda: look
            runtime._relocalise(np.zeros((200, 3)), look)
        finally:
            runtime.client.close()
    assert runtime.relocalizer.calls == 2
    # Commanded in odometry's frame: the relocalised error, driven out.
    (goal,) = sent[0]["path"]
    assert goal[0] == odometry.x_m and abs(goal[1] - (odometry.y_m - 0.0032)) < 1e-9
    assert abs(math.degrees(goal[2]) % 360 - (odometry.yaw_deg - 0.37) % 360) < 1e-9
    # Odometry is believed to stand at the goal sent (the wire's heading is wrapped to [-pi, pi)).
    assert (runtime.believed.x_m, runtime.believed.y_m) == (goal[0], goal[1])
    assert abs((runtime.believed.yaw_deg - math.degrees(goal[2]) + 180) % 360 - 180) < 1e-9
    # In the world it stands at the candidate.
    assert math.hypot(runtime.located.x_m - candidate.x_m, runtime.located.y_m - candidate.y_m) < 1e-9
    assert abs((runtime.located.yaw_deg - candidate.yaw_deg + 180) % 360 - 180) < 1e-9
