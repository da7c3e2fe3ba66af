"""The `ario/1` key space and messages (spec/zenoh.md): ROS 2 CDR for the streams, JSON for
commands, each validated on receipt. zenoh itself stays out of this module."""

from __future__ import annotations

import json
import math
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

MAX_PATH_POINTS = 1000
"""Waypoints in one base/goto."""
MAX_TRAJECTORY_POINTS = 10_000
"""Points in one arm/execute."""
MAX_TIMEOUT_S = 3600.0
"""The longest timeout or trajectory a command may ask for, s."""


class _Command(BaseModel):
    # Strict: a number is a JSON number (not a string or a boolean) and finite (NaN and
    # 1e999 are refused); unknown fields are ignored (spec).
    model_config = ConfigDict(extra="ignore", strict=True, allow_inf_nan=False)
    id: str = Field(min_length=1, max_length=128)


class GotoRequest(_Command):
    path: list[tuple[float, float, float]] = Field(
        min_length=1, max_length=MAX_PATH_POINTS, description="waypoints [x m, y m, yaw rad], world frame"
    )
    timeout_s: float = Field(60.0, gt=0, le=MAX_TIMEOUT_S)


class TrajectoryPoint(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True, allow_inf_nan=False)
    q: list[float] = Field(max_length=64, description="joint positions, rad")
    t: float = Field(ge=0, le=MAX_TIMEOUT_S, description="time from the start, s")


class ArmRequest(_Command):
    joint_names: list[str] = Field(max_length=64)
    points: list[TrajectoryPoint] = Field(min_length=1, max_length=MAX_TRAJECTORY_POINTS)
    timeout_s: float = Field(60.0, gt=0, le=MAX_TIMEOUT_S)
    motion: str = Field("", max_length=200, description="what the motion is, for logs and reports (optional)")


class GripperRequest(_Command):
    width_m: float = Field(ge=0)
    effort: float = Field(1.0, ge=0, le=1, description="fraction of the gripper's maximum force")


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


@dataclass(frozen=True)
class CommandBounds:
    """What a command may ask of one robot, from its robot file and URDF: the physical limits
    a message is checked against on receipt, before anything moves."""

    joint_names: tuple[str, ...]
    joint_lower_rad: tuple[float, ...]
    joint_upper_rad: tuple[float, ...]
    gripper_max_m: float
    """The widest opening, m."""
    base_reach_m: float = 20.0
    """A waypoint is at most this far from where the base stands, m."""
    joint_tolerance_rad: float = 1e-3
    """A joint target may pass its URDF limit by this much (rounding of a planned path), rad."""


def waypoint(x_m: float, y_m: float, yaw_deg: float) -> list[float]:
    """A base/goto waypoint [x m, y m, yaw rad] with the heading wrapped to [-pi, pi): a pose
    composed of others (a correction: target + odometry - measured) may carry any number of
    turns, and a driver refuses a heading that is not an angle."""
    return [x_m, y_m, math.radians((yaw_deg + 180.0) % 360.0 - 180.0)]


def check_bounds(kind: str, req: _Command, bounds: CommandBounds, base_xy_m: tuple[float, float]) -> None:
    """MessageError naming the field and the rule when a well-formed command asks for what this
    robot cannot do (a goal out of reach, a joint past its limit, a width past the spread)."""

    def fail(field: str, rule: str) -> None:
        raise MessageError(f"{kind}: {field}: {rule}")

    if isinstance(req, GotoRequest):
        for i, (x, y, yaw) in enumerate(req.path):
            d = math.hypot(x - base_xy_m[0], y - base_xy_m[1])
            if d > bounds.base_reach_m:
                fail(f"path.{i}", f"{d:.3g} m from the base, over its {bounds.base_reach_m:g} m reach")
            if abs(yaw) > 2 * math.pi:
                fail(f"path.{i}.2", f"heading {yaw:.3g} rad is not an angle in [-2 pi, 2 pi]")
    elif isinstance(req, ArmRequest):
        if tuple(req.joint_names) != bounds.joint_names:
            fail("joint_names", f"must be {list(bounds.joint_names)}")
        prev_t = 0.0
        for i, point in enumerate(req.points):
            if len(point.q) != len(bounds.joint_names):
                fail(f"points.{i}.q", f"{len(point.q)} values for {len(bounds.joint_names)} joints")
            for j, (v, lo, hi) in enumerate(zip(point.q, bounds.joint_lower_rad, bounds.joint_upper_rad)):
                if not lo - bounds.joint_tolerance_rad <= v <= hi + bounds.joint_tolerance_rad:
                    fail(
                        f"points.{i}.q.{j}",
                        f"{v:.4g} rad is outside {bounds.joint_names[j]}'s limits [{lo:.4g}, {hi:.4g}]",
                    )
            if point.t < prev_t:
                fail(f"points.{i}.t", f"{point.t:.4g} s is before the previous point's {prev_t:.4g} s")
            prev_t = point.t
    elif isinstance(req, GripperRequest) and req.width_m > bounds.gripper_max_m + 1e-9:
        fail("width_m", f"{req.width_m:.4g} m is over the gripper's {bounds.gripper_max_m:g} m spread")


def parse_request(
    kind: str, payload: bytes, bounds: CommandBounds | None = None, base_xy_m: tuple[float, float] = (0.0, 0.0)
) -> _Command:
    """A validated command, or MessageError (oversized, not JSON, missing, ill-typed or not
    finite fields; with `bounds`, beyond what the robot standing at `base_xy_m` can do)."""
    if len(payload) > MAX_COMMAND_BYTES:
        raise MessageError(f"{kind}: {len(payload)} bytes is over the {MAX_COMMAND_BYTES}-byte limit")
    try:
        req = REQUESTS[kind].model_validate_json(payload)
    except ValidationError as exc:
        e = exc.errors()[0]
        if e["type"] == "json_invalid":
            raise MessageError(f"{kind}: not JSON ({e['msg']})") from None
        raise MessageError(f"{kind}: {'.'.join(str(p) for p in e['loc']) or '(message)'}: {e['msg']}") from None
    if bounds is not None:
        check_bounds(kind, req, bounds, base_xy_m)
    return req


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
    return _T["std_msgs/msg/Header"](
        stamp=_T["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9)),
        frame_id=frame,
    )


def _stamp_ns(header) -> int:
    """The header's stamp, ns; MessageError for a time before 1970 or a nanosecond field past a second."""
    sec, nsec = int(header.stamp.sec), int(header.stamp.nanosec)
    if sec < 0 or not 0 <= nsec < 10**9:
        raise MessageError(f"header.stamp: sec {sec}, nanosec {nsec} is not a time (sec >= 0, 0 <= nanosec < 1e9)")
    return sec * 10**9 + nsec


def encode_odometry(stamp_ns: int, x_m: float, y_m: float, yaw_rad: float) -> bytes:
    """nav_msgs/msg/Odometry of a planar base."""
    Vec, Quat = _T["geometry_msgs/msg/Vector3"], _T["geometry_msgs/msg/Quaternion"]
    pose = _T["geometry_msgs/msg/Pose"](
        position=_T["geometry_msgs/msg/Point"](x=x_m, y=y_m, z=0.0),
        orientation=Quat(x=0.0, y=0.0, z=float(np.sin(yaw_rad / 2)), w=float(np.cos(yaw_rad / 2))),
    )
    msg = _T["nav_msgs/msg/Odometry"](
        header=_header(stamp_ns, "odom"),
        child_frame_id="base_link",
        pose=_T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=_T["geometry_msgs/msg/TwistWithCovariance"](
            twist=_T["geometry_msgs/msg/Twist"](linear=Vec(x=0.0, y=0.0, z=0.0), angular=Vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36),
        ),
    )
    return bytes(_TS.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def decode_odometry(data: bytes) -> tuple[int, float, float, float]:
    """(stamp ns, x m, y m, yaw rad); MessageError on malformed bytes, a bad stamp, a position
    that is not finite or an orientation that is not a unit quaternion."""
    msg = _decode(data, "nav_msgs/msg/Odometry")
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    values = (p.x, p.y, q.x, q.y, q.z, q.w)
    if not all(math.isfinite(v) for v in values):
        raise MessageError(f"nav_msgs/msg/Odometry: pose: not finite {values}")
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if abs(norm - 1.0) > 1e-3:
        raise MessageError(f"nav_msgs/msg/Odometry: pose.orientation: not a unit quaternion (norm {norm:.6g})")
    return _stamp_ns(msg.header), float(p.x), float(p.y), float(2 * np.arctan2(q.z, q.w))


def encode_joint_state(stamp_ns: int, names: list[str], q: list[float]) -> bytes:
    msg = _T["sensor_msgs/msg/JointState"](
        header=_header(stamp_ns, "base_link"),
        name=list(names),
        position=np.asarray(q, dtype=np.float64),
        velocity=np.zeros(0),
        effort=np.zeros(0),
    )
    return bytes(_TS.serialize_cdr(msg, "sensor_msgs/msg/JointState"))


def decode_joint_state(data: bytes) -> tuple[int, list[str], list[float]]:
    """(stamp ns, names, positions); MessageError unless there is one finite position per name."""
    msg = _decode(data, "sensor_msgs/msg/JointState")
    q = [float(v) for v in msg.position]
    if len(q) != len(msg.name):
        raise MessageError(f"sensor_msgs/msg/JointState: position: {len(q)} values for {len(msg.name)} names")
    if not all(math.isfinite(v) for v in q):
        raise MessageError(f"sensor_msgs/msg/JointState: position: not finite {q}")
    return _stamp_ns(msg.header), list(msg.name), q


def encode_cloud(stamp_ns: int, frame: str, points: np.ndarray, rgb: np.ndarray) -> bytes:
    """An organised sensor_msgs/msg/PointCloud2 (h, w) with float32 x y z and packed rgb."""
    h, w = points.shape[:2]
    PF = _T["sensor_msgs/msg/PointField"]
    rgb_u32 = (
        (rgb[..., 0].astype(np.uint32) << 16) | (rgb[..., 1].astype(np.uint32) << 8) | rgb[..., 2].astype(np.uint32)
    )
    buf = np.empty((h, w, 4), dtype=np.float32)
    buf[..., :3] = points
    buf[..., 3] = rgb_u32.view(np.float32)
    fields = [PF(name=n, offset=4 * i, datatype=PF.FLOAT32, count=1) for i, n in enumerate(("x", "y", "z", "rgb"))]
    msg = _T["sensor_msgs/msg/PointCloud2"](
        header=_header(stamp_ns, frame),
        height=h,
        width=w,
        fields=fields,
        is_bigendian=False,
        point_step=16,
        row_step=16 * w,
        data=buf.reshape(-1).view(np.uint8),
        is_dense=False,
    )
    return bytes(_TS.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2"))


def decode_cloud(data: bytes) -> tuple[int, str, np.ndarray, np.ndarray]:
    """(stamp ns, frame, points (h, w, 3) float32 with NaN, rgb (h, w, 3) uint8)."""
    msg = _decode(data, "sensor_msgs/msg/PointCloud2")
    names = [f.name for f in msg.fields]
    if names[:4] != ["x", "y", "z", "rgb"] or msg.point_step != 16 or len(msg.data) != msg.height * msg.width * 16:
        raise MessageError(
            f"PointCloud2: expected fields x y z rgb, 16-byte points, got {names} / {msg.point_step} bytes"
        )
    buf = np.frombuffer(bytes(msg.data), dtype=np.float32).reshape(msg.height, msg.width, 4)
    packed = buf[..., 3].copy().view(np.uint32)
    rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)
    points = buf[..., :3].copy()
    # A depth camera marks a pixel without a return by NaN; an infinite coordinate is dropped
    # the same way, point by point, not the whole cloud.
    points[~np.isfinite(points).all(axis=-1)] = np.nan
    return _stamp_ns(msg.header), msg.header.frame_id, points, rgb


def _decode(data: bytes, msgtype: str):
    try:
        return _TS.deserialize_cdr(data, msgtype)
    except Exception as exc:  # rosbags raises assorted errors on truncated or garbled bytes
        raise MessageError(f"{msgtype}: malformed CDR ({type(exc).__name__}: {exc})") from None
