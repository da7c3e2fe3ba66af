"""What a run writes to its recording (tamp-run/1, docs/contracts.md): the configuration, the
driver's streams and commands as they pass, and each view with the world model made of it,
in the robot's time. Without a recording nothing is written and the clock is not even read (on
the simulator it is a query). A failure to record is logged and never stops the robot's task.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

import numpy as np

from bridge import foxglove
from bridge.recording import NoRecording, RunRecording, cloud_digest
from bridge.schema import Keys
from perception.render import T_world_optical
from tamp.geometry import Pose2
from tamp.visibility import T_world_base
from tamp.world import Scene, Workspace, scene_to_dict, shape_to_dict

log = logging.getLogger("tamp.runtime")


class RunRecorder:
    """The runtime's side of a `RunRecording`."""

    def __init__(self, recording: RunRecording | None, clock: Callable[[], float], keys: Keys) -> None:
        self.recording = recording or NoRecording()
        self.clock = clock
        self._streams = {
            keys.odom: ("/odom", "nav_msgs/msg/Odometry"),
            keys.joint_states: ("/joint_states", "sensor_msgs/msg/JointState"),
            keys.head_points: ("/head/points", "sensor_msgs/msg/PointCloud2"),
            keys.wrist_points: ("/wrist/points", "sensor_msgs/msg/PointCloud2"),
        }

    def json(self, topic: str, schema: str, data, time_s: float | None = None) -> None:
        """A JSON message at the robot's time (or at `time_s`)."""
        if self.recording.active:
            t = self.clock() if time_s is None else time_s
            self.recording.json(topic, schema, data, int(t * 1e9))

    def stream(self, key: str, payload: bytes, stamp_ns: int) -> None:
        topic, msgtype = self._streams[key]
        self.recording.ros(topic, msgtype, payload, stamp_ns)

    def command(self, key: str, request: dict, reply: dict | None, error: str | None, round_trip_s: float) -> None:
        self.json(
            "/tamp/commands",
            "tamp.Command",
            {
                "key": key,
                "request": request,
                "reply": reply,
                "error": error,
                "round_trip_ms": round(round_trip_s * 1000, 3),
            },
        )

    def config(self, options: dict, template: Scene, robot_key: str) -> None:
        scene = scene_to_dict(template)
        scene["robot"] = str(template.robot.source)
        robot_file = template.robot.source
        self.recording.config(
            {
                "options": options,
                "scene": scene,
                "robot": robot_key,
                "robot_file": {
                    "path": str(robot_file),
                    "text": robot_file.read_text() if robot_file.is_file() else None,
                },
                # What the run planned and moved with, where a caller changed the file's in
                # memory (candidates beside the cell, a held object's clearance): a replay
                # without them would plan with other candidates.
                "robot_settings": {
                    "planning": template.robot.planning.model_dump(mode="json"),
                    "motion": template.robot.motion.model_dump(mode="json"),
                },
            }
        )
        T_base_optical = T_world_optical(template.robot.head_camera, Pose2(0.0, 0.0, 0.0))
        self.recording.tf(0, [(foxglove.BASE_FRAME, "head_camera_optical", T_base_optical)], static=True)

    def view(self, index: int, look, robot_pose: int, workspace: Workspace, remembered: tuple = ()) -> None:
        """View `index` (a runtime `Look`): its pose, the world model made of it, the objects the
        world model kept from before it (`WorldTracker.remembered`, which `tamp replan` restores),
        and Foxglove's scene and cloud."""
        if not self.recording.active:
            return
        try:
            self._write_view(index, look, robot_pose, workspace, remembered)
        except Exception:  # a recording must never stop the robot's task
            log.exception("recording view %d failed", index)

    def _write_view(self, index: int, look, robot_pose: int, workspace: Workspace, remembered: tuple) -> None:
        t = self.clock()
        self.json(
            "/tamp/view",
            "tamp.View",
            {
                "view": index,
                "stamp_ns": look.stamp_ns,
                "base": [look.base.x_m, look.base.y_m, look.base.yaw_deg],
                "robot_pose": robot_pose,
                "target_seen": look.obs.target_pose is not None,
                "cloud_sha1": cloud_digest(look.points_optical),
                "remembered": [
                    {"id": o.id, "shape": shape_to_dict(o.shape), "pose": o.pose.as_list()} for o in remembered
                ],
            },
            t,
        )
        self.json("/tamp/world", "tamp.Scene", scene_to_dict(look.scene), t)
        self.recording.tf(look.stamp_ns, [(foxglove.WORLD_FRAME, foxglove.BASE_FRAME, T_world_base(look.base))])
        self.recording.json(
            "/foxglove/tf", "foxglove.FrameTransform", foxglove.frame_transform(look.stamp_ns, look.base), look.stamp_ns
        )
        boards = [(np.asarray(lo), np.asarray(hi)) for lo, hi in workspace.boards()]
        self.recording.json(
            "/foxglove/scene",
            "foxglove.SceneUpdate",
            foxglove.scene_update(look.stamp_ns, look.scene, boards, look.obs.target_pose is not None),
            look.stamp_ns,
        )
        step = max(1, len(look.points_world) // 40000)
        self.recording.json(
            "/foxglove/points",
            "foxglove.PointCloud",
            foxglove.point_cloud(look.stamp_ns, look.points_world[::step], look.rgb[::step]),
            look.stamp_ns,
        )
