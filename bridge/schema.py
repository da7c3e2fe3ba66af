"""The `ario/1` key space and messages (spec/zenoh.md): ROS 2 CDR for the streams, JSON for
commands, each validated on receipt. zenoh itself stays out of this module."""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from rosbags.typesys import Stores, get_typestore

SCHEMA_VERSION = "ario/1"
MAX_COMMAND_BYTES = 1 << 20
"""A command larger than this is refused unread (1 MiB)."""

_TS = get_typestore(Stores.ROS2_HUMBLE)
_T = _TS.types


@dataclass(frozen=True)
class Keys:
    """Every key of one robot."""

    robot: str = "ario"

    def _k(self, suffix: str) -> str:
        return f"ario/{self.robot}/{suffix}"

    @property
    def odom(self) -> str:
        return self._k("odom")

    @property
    def joint_states(self) -> str:
        return self._k("joint_states")

    @property
    def head_points(self) -> str:
        return self._k("head/points")

    @property
    def wrist_points(self) -> str:
        return self._k("wrist/points")

    @property
    def base_goto(self) -> str:
        return self._k("base/goto")

    @property
    def arm_execute(self) -> str:
        return self._k("arm/execute")

    @property
    def gripper(self) -> str:
        return self._k("gripper/command")

    @property
    def head_capture(self) -> str:
        return self._k("head/capture")

    @property
    def stop(self) -> str:
        return self._k("stop")

    @property
    def driver_token(self) -> str:
        return self._k("driver")

    @property
    def runtime_token(self) -> str:
        return self._k("runtime")

    @property
    def status(self) -> str:
        return self._k("tamp/status")

    @property
    def plan(self) -> str:
        return self._k("tamp/plan")

    @property
    def sim_truth(self) -> str:
        """The simulated driver's ground truth (not part of a real driver): JSON on request."""
        return self._k("sim/truth")


# -- commands ---------------------------------------------------------------------------------

class _Command(BaseModel):
    model_config = ConfigDict(extra="ignore")  # unknown fields are ignored (spec)
    id: str = Field(min_length=1, max_length=128)


class GotoRequest(_Command):
    path: list[tuple[float, float, float]] = Field(min_length=1, description="waypoints [x m, y m, yaw rad], world frame")
    timeout_s: float = Field(60.0, gt=0)


class TrajectoryPoint(BaseModel):
    model_config = ConfigDict(extra="ignore")
    q: list[float] = Field(description="joint positions, rad")
    t: float = Field(ge=0, description="time from the start, s")


class ArmRequest(_Command):
    joint_names: list[str]
    points: list[TrajectoryPoint] = Field(min_length=1)
    timeout_s: float = Field(60.0, gt=0)


class GripperRequest(_Command):
    width_m: float = Field(ge=0, le=0.2)
    effort: float = Field(1.0, ge=0)


class CaptureRequest(_Command):
    pass


class StopRequest(_Command):
    reason: str = ""


REQUESTS: dict[str, type[_Command]] = {
    "base/goto": GotoRequest,
    "arm/execute": ArmRequest,
    "gripper/command": GripperRequest,
    "head/capture": CaptureRequest,
    "stop": StopRequest,
}


class MessageError(ValueError):
    """A message broke the schema: what and why, for the log and the reply."""


def parse_request(kind: str, payload: bytes) -> _Command:
    """A validated command, or MessageError (oversized, not JSON, missing or ill-typed fields)."""
    if len(payload) > MAX_COMMAND_BYTES:
        raise MessageError(f"{kind}: {len(payload)} bytes is over the {MAX_COMMAND_BYTES}-byte limit")
    try:
        data = json.loads(payload)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MessageError(f"{kind}: not JSON ({exc})") from None
    try:
        return REQUESTS[kind].model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        raise MessageError(f"{kind}: {'.'.join(str(p) for p in e['loc']) or '(message)'}: {e['msg']}") from None


def request_id(payload: bytes) -> str | None:
    """The id of a request whose body is otherwise invalid, if it has one (for the error reply)."""
    try:
        rid = json.loads(payload).get("id")
        return rid if isinstance(rid, str) else None
    except Exception:
        return None


def dumps(data: dict[str, Any]) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":")).encode()


# -- streams (CDR) ----------------------------------------------------------------------------

def _header(stamp_ns: int, frame: str):
    return _T["std_msgs/msg/Header"](stamp=_T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9)), frame_id=frame)


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def encode_odometry(stamp_ns: int, x_m: float, y_m: float, yaw_rad: float) -> bytes:
    """nav_msgs/msg/Odometry of a planar base."""
    Vec, Quat = _T["geometry_msgs/msg/Vector3"], _T["geometry_msgs/msg/Quaternion"]
    pose = _T["geometry_msgs/msg/Pose"](position=_T["geometry_msgs/msg/Point"](x=x_m, y=y_m, z=0.0),
                                        orientation=Quat(x=0.0, y=0.0, z=float(np.sin(yaw_rad / 2)), w=float(np.cos(yaw_rad / 2))))
    msg = _T["nav_msgs/msg/Odometry"](
        header=_header(stamp_ns, "odom"), child_frame_id="base_link",
        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=_T["geometry_msgs/msg/TwistWithCovariance"](twist=_T["geometry_msgs/msg/Twist"](linear=Vec(x=0.0, y=0.0, z=0.0), angular=Vec(x=0.0, y=0.0, z=0.0)), covariance=np.zeros(36)),
    )
    return bytes(_TS.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def decode_odometry(data: bytes) -> tuple[int, float, float, float]:
    """(stamp ns, x m, y m, yaw rad); MessageError on malformed bytes."""
    msg = _decode(data, "nav_msgs/msg/Odometry")
    q = msg.pose.pose.orientation
    return _stamp_ns(msg.header), float(msg.pose.pose.position.x), float(msg.pose.pose.position.y), float(2 * np.arctan2(q.z, q.w))


def encode_joint_state(stamp_ns: int, names: list[str], q: list[float]) -> bytes:
    msg = _T["sensor_msgs/msg/JointState"](header=_header(stamp_ns, "base_link"), name=list(names), position=np.asarray(q, dtype=np.float64),
                                          velocity=np.zeros(0), effort=np.zeros(0))
    return bytes(_TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def decode_joint_state(data: bytes) -> tuple[int, list[str], list[float]]:
    msg = _decode(data, "sensor_msgs/msg/JointState")
    return _stamp_ns(msg.header), list(msg.name), [float(v) for v in msg.position]


def encode_cloud(stamp_ns: int, frame: str, points: np.ndarray, rgb: np.ndarray) -> bytes:
    """An organised sensor_msgs/msg/PointCloud2 (h, w) with float32 x y z and packed rgb."""
    h, w = points.shape[:2]
    PF = _T["sensor_msgs/msg/PointField"]
    rgb_u32 = (rgb[..., 0].astype(np.uint32) << 16) | (rgb[..., 1].astype(np.uint32) << 8) | rgb[..., 2].astype(np.uint32)
    buf = np.empty((h, w, 4), dtype=np.float32)
    buf[..., :3] = points
    buf[..., 3] = rgb_u32.view(np.float32)
    fields = [PF(name=n, offset=4 * i, datatype=PF.FLOAT32, count=1) for i, n in enumerate(("x", "y", "z", "rgb"))]
    msg = _T["sensor_msgs/msg/PointCloud2"](header=_header(stamp_ns, frame), height=h, width=w, fields=fields, is_bigendian=False,
                                           point_step=16, row_step=16 * w, data=buf.reshape(-1).view(np.uint8), is_dense=False)
    return bytes(_TS.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


def decode_cloud(data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
    """(stamp ns, frame, points (h, w, 3) float32 with NaN, rgb (h, w, 3) uint8)."""
    msg = _decode(data, "sensor_msgs/msg/PointCloud2")
    names = [f.name for f in msg.fields]
    if names[:4] != ["x", "y", "z", "rgb"] or msg.point_step != 16 or len(msg.data) != msg.height * msg.width * 16:
        raise MessageError(f"PointCloud2: expected fields x y z rgb, 16-byte points, got {names} / {msg.point_step} bytes")
    buf = np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(msg.height, msg.width, 4)
    packed = buf[..., 3].copy().view(np.uint32)
    rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)
    return _stamp_ns(msg.header), msg.header.frame_id, buf[..., :3].copy(), rgb


def _decode(data: bytes, msgtype: str):
    try:
        return _TS.deserialize_cdr(data, msgtype)
    except Exception as exc:  # rosbags raises assorted errors on truncated or garbled bytes
        raise MessageError(f"{msgtype}: malformed CDR ({type(exc).__name__}: {exc})") from None
