"""Runs to MCAP and back (DESIGN.md data flow 6).

`RunRecording` writes one run: the driver's streams as received (ROS 2 CDR with their message
definitions, so ROS tools and Foxglove read them: `/odom`, `/joint_states`, `/head/points`), the
runtime's localisation as `/tf` and `/tf_static`, the commands with their replies, the status,
every plan and what it was planned from, the perceived world model of every view and the
resolved configs (JSON channels, `/tamp/...`), and Foxglove's well-known JSON messages
(`/foxglove/...`). Chunks go to disk as they fill, so a killed run leaves a file readable up to
its last complete chunk.

`read_log` reads such a file, or a ROS 2 bag in MCAP (`ros2 bag record`), record by record
with mcap's stream reader (a file with no summary still reads) and mcap's ROS 2 decoder.
mcap types stay inside this module.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from rosbags.typesys import Stores, get_typestore

from bridge import foxglove
from tamp.errors import LogError
from tamp.geometry import Pose2

log = logging.getLogger("tamp.recording")
FORMAT = "tamp-run/1"
"""The `format` of a recording's `/tamp/config` message."""
CHUNK_BYTES = 4 << 20
"""Messages are compressed and written in chunks of about this size."""

_TS = get_typestore(Stores.ROS2_HUMBLE)
_T = _TS.types


@dataclass(frozen=True)
class Topics:
    """Where a log keeps what planning needs; defaults are ours and ROS 2 conventions."""

    cloud: str = "/head/points"
    """sensor_msgs/msg/PointCloud2 of the head camera."""
    odom: str = "/odom"
    """nav_msgs/msg/Odometry of the base (used when /tf has no world -> base transform)."""
    tf: str = "/tf"
    tf_static: str = "/tf_static"
    world_frame: str = "world"
    """The fixed frame of /tf (often `map` or `odom` in a ROS 2 bag)."""
    base_frame: str = "base_link"


# -- writing ----------------------------------------------------------------------------------------


class RunRecording:
    """One run's MCAP file. Thread-safe: stream callbacks and the runtime both write."""

    active = True

    def __init__(self, path: str | Path, topics: Topics = Topics(), chunk_bytes: int = CHUNK_BYTES) -> None:
        self.path, self.topics = Path(path), topics
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="ario-tamp")
        self._channels: dict[str, int] = {}
        self._lock = threading.Lock()
        self.messages = 0

    def _channel(self, topic: str, schema: str, encoding: str, schema_encoding: str, schema_data: bytes) -> int:
        if topic not in self._channels:
            sid = self._writer.register_schema(schema, schema_encoding, schema_data)
            self._channels[topic] = self._writer.register_channel(topic, encoding, sid)
        return self._channels[topic]

    def ros(self, topic: str, msgtype: str, cdr: bytes, log_time_ns: int) -> None:
        """A ROS 2 message as received (CDR with its 4-byte encapsulation header)."""
        with self._lock:
            cid = self._channel(
                topic, msgtype, "cdr", "ros2msg", _TS.generate_msgdef(msgtype, ros_version=2)[0].encode()
            )
            self._add(cid, cdr, log_time_ns)

    def json(self, topic: str, schema: str, data: dict | str, log_time_ns: int) -> None:
        """A JSON message; `schema` is a Foxglove schema name or one of ours (`tamp.*`)."""
        body = data if isinstance(data, str) else json.dumps(data, separators=(",", ":"))
        with self._lock:
            schema_json = foxglove.SCHEMAS.get(schema, {"type": "object", "title": schema})
            cid = self._channel(topic, schema, "json", "jsonschema", json.dumps(schema_json).encode())
            self._add(cid, body.encode(), log_time_ns)

    def _add(self, cid: int, data: bytes, log_time_ns: int) -> None:
        t = max(0, int(log_time_ns))
        self._writer.add_message(cid, log_time=t, data=data, publish_time=t)
        self.messages += 1

    def config(self, data: dict[str, Any], log_time_ns: int = 0) -> None:
        """The resolved configs of the run, as a message and as MCAP metadata."""
        self.json("/tamp/config", "tamp.Config", {"format": FORMAT, **data}, log_time_ns)
        with self._lock:
            self._writer.add_metadata("tamp.config", {k: json.dumps(v) for k, v in data.items()})

    def tf(self, stamp_ns: int, transforms: list[tuple[str, str, np.ndarray]], static: bool = False) -> None:
        """tf2_msgs/msg/TFMessage of (parent, child, 4x4) transforms."""
        items = []
        for parent, child, T in transforms:
            q = _quaternion(T[:3, :3])
            items.append(
                _T["geometry_msgs/msg/TransformStamped"](
                    header=_T["std_msgs/msg/Header"](
                        stamp=_T["builtin_interfaces/msg/Time"](
                            sec=int(stamp_ns // 10**9), nanosec=int(stamp_ns % 10**9)
                        ),
                        frame_id=parent,
                    ),
                    child_frame_id=child,
                    transform=_T["geometry_msgs/msg/Transform"](
                        translation=_T["geometry_msgs/msg/Vector3"](
                            x=float(T[0, 3]), y=float(T[1, 3]), z=float(T[2, 3])
                        ),
                        rotation=_T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3]),
                    ),
                )
            )
        msg = _T["tf2_msgs/msg/TFMessage"](transforms=items)
        self.ros(
            self.topics.tf_static if static else self.topics.tf,
            "tf2_msgs/msg/TFMessage",
            bytes(_TS.serialize_cdr(msg, "tf2_msgs/msg/TFMessage")),
            stamp_ns,
        )

    def close(self) -> None:
        with self._lock:
            self._writer.finish()
            self._file.close()


class NoRecording:
    """What the runtime writes to when nothing is recorded: every call costs nothing."""

    active = False
    messages = 0

    def __getattr__(self, name):
        return lambda *args, **kwargs: None


def _quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = s / 4
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        q = (v[0], v[1], v[2], (R[k, j] - R[j, k]) / s)
    return tuple(float(x) for x in q)


def matrix(translation, rotation_xyzw) -> np.ndarray:
    """A 4x4 transform from a translation and an (x, y, z, w) quaternion."""
    x, y, z, w = rotation_xyzw
    n = np.sqrt(x * x + y * y + z * z + w * w) or 1.0
    x, y, z, w = x / n, y / n, z / n, w / n
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = translation
    return T


def planar(T: np.ndarray) -> Pose2:
    """The SE(2) part of a 3D transform: x, y and the yaw of its x axis."""
    return Pose2(float(T[0, 3]), float(T[1, 3]), float(np.degrees(np.arctan2(T[1, 0], T[0, 0]))))


# -- reading ----------------------------------------------------------------------------------------


@dataclass
class LogMessage:
    topic: str
    log_time_ns: int
    schema: str
    encoding: str
    data: bytes


@dataclass
class RunLog:
    """The messages of one log by topic, decoded on demand."""

    path: Path
    messages: dict[str, list[LogMessage]] = field(default_factory=dict)
    truncated: str | None = None
    """Why reading stopped early (a killed run's file ends in a partial chunk), or None."""
    _decoders: DecoderFactory = field(default_factory=DecoderFactory)
    _schemas: dict[str, Schema] = field(default_factory=dict)

    def topic(self, name: str) -> list[LogMessage]:
        return self.messages.get(name, [])

    def decode(self, msg: LogMessage) -> Any:
        """JSON as Python data; CDR through mcap's ROS 2 decoder (message attributes as in ROS)."""
        if msg.encoding == "json":
            try:
                return json.loads(msg.data)
            except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
                raise LogError(self.path, f"{msg.topic} at {msg.log_time_ns / 1e9:.3f} s: not JSON ({exc})") from None
        if msg.encoding == "cdr":
            decoder = self._decoders.decoder_for("cdr", self._schemas[msg.topic])
            if decoder is not None:
                try:
                    return decoder(msg.data)
                except Exception as exc:  # the decoder raises assorted errors on garbled bytes
                    raise LogError(
                        self.path,
                        f"{msg.topic} at {msg.log_time_ns / 1e9:.3f} s: malformed {msg.schema} ({type(exc).__name__}: "
                        f"{exc})",
                    ) from None
        raise LogError(self.path, f"{msg.topic}: cannot decode {msg.encoding} messages of schema {msg.schema}")

    def summary(self) -> str:
        return ", ".join(f"{t} ({len(m)} x {m[0].schema})" for t, m in sorted(self.messages.items())) or "nothing"


def read_log(path: str | Path) -> RunLog:
    """Every message of an MCAP file, in file order. A file cut short is read up to its last
    complete record (a warning says so); a file that is not MCAP is a LogError."""
    path = Path(path)
    if not path.is_file():
        raise LogError(path, "no such file")
    out = RunLog(path)
    channels: dict[int, Channel] = {}
    schemas: dict[int, Schema] = {}
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False)
        records = iter(reader.records)
        n, footer = 0, False
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as exc:  # McapError, struct.error, or the decompressor on a chunk cut short
                if n == 0:
                    raise LogError(path, f"is not a readable MCAP file ({type(exc).__name__}: {exc})") from None
                out.truncated = (
                    f"the file ends inside a record after byte {f.tell()} ({type(exc).__name__}); read what came before"
                )
                log.warning("%s: %s", path, out.truncated)
                break
            n += 1
            if isinstance(rec, Footer):
                footer = True
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                ch = channels.get(rec.channel_id)
                if ch is None:
                    continue
                sc = schemas.get(ch.schema_id)
                out._schemas.setdefault(ch.topic, sc)
                out.messages.setdefault(ch.topic, []).append(
                    LogMessage(ch.topic, rec.log_time, sc.name if sc else "", ch.message_encoding, bytes(rec.data))
                )
    if not footer and out.truncated is None:
        out.truncated = "the file has no footer (its writer did not finish: killed?); read every complete chunk"
        log.warning("%s: %s", path, out.truncated)
    return out


def view_clouds(log: RunLog, views: list[dict]) -> list[LogMessage | None]:
    """The cloud each recorded view used; None where it is missing. Captures without motion
    between them share a stamp (the simulated clock stands still) and a view may perceive a cloud
    again, so a view with `cloud_sha1` takes the cloud of that stamp whose points have that digest;
    one without takes the clouds of its stamp in stream order."""
    clouds = log.topic("/head/points")
    digests: dict[int, str] = {}  # each cloud decoded and hashed once, however many views ask

    def digest_of(j: int) -> str:
        if j not in digests:
            digests[j] = cloud_digest(cloud_arrays(log.decode(clouds[j]))[0])
        return digests[j]

    out: list[LogMessage | None] = []
    k = 0
    for v in views:
        digest = v.get("cloud_sha1")
        same_stamp = [j for j, c in enumerate(clouds) if c.log_time_ns == v["stamp_ns"]]
        if digest is not None:
            match = [j for j in same_stamp if digest_of(j) == digest]
        else:
            match = [j for j in same_stamp if j >= k]
        if not match:
            out.append(None)
        else:
            out.append(clouds[match[0]])
            k = match[0] + 1
    return out


def cloud_digest(points: np.ndarray) -> str:
    """SHA-1 of an organised cloud's points as float32: which of several clouds with one stamp a
    view perceived (the runtime records it, `tamp replan` matches it)."""
    return hashlib.sha1(np.ascontiguousarray(points, dtype=np.float32).tobytes()).hexdigest()


# -- decoded messages -------------------------------------------------------------------------------


def stamp_ns(msg) -> int:
    """The header stamp of a decoded ROS 2 message."""
    return int(msg.header.stamp.sec) * 10**9 + int(msg.header.stamp.nanosec)


_PF_DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


def cloud_arrays(msg) -> tuple[np.ndarray, np.ndarray]:
    """A decoded sensor_msgs/msg/PointCloud2 as (h, w, 3) float32 points (NaN where invalid) and
    (h, w, 3) uint8 colours (zero without an rgb / rgba field); any field layout."""
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in "xyz" if n not in fields]
    if missing:
        raise ValueError(f"PointCloud2 without field(s) {', '.join(missing)} (has {', '.join(fields)})")
    h, w, step = int(msg.height), int(msg.width), int(msg.point_step)
    raw = np.frombuffer(bytes(msg.data), dtype=np.uint8)
    if len(raw) < h * w * step:
        raise ValueError(
            f"PointCloud2 data holds {len(raw)} bytes, {h} x {w} points of {step} bytes need {h * w * step}"
        )
    rows = raw[: h * int(msg.row_step)].reshape(h, int(msg.row_step))[:, : w * step].reshape(h, w, step)
    order = ">" if msg.is_bigendian else "<"

    def column(f) -> np.ndarray:
        dt = np.dtype(order + _PF_DTYPES[int(f.datatype)])
        return np.ascontiguousarray(rows[:, :, int(f.offset) : int(f.offset) + dt.itemsize]).view(dt)[..., 0]

    points = np.stack([column(fields[n]).astype(np.float32) for n in "xyz"], axis=-1)
    rgb = np.zeros((h, w, 3), dtype=np.uint8)
    colour = fields.get("rgb") or fields.get("rgba")
    if colour is not None:
        packed = np.ascontiguousarray(rows[:, :, int(colour.offset) : int(colour.offset) + 4]).view(order + "u4")[
            ..., 0
        ]
        rgb = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255], axis=-1).astype(np.uint8)
    return points, rgb


class TfTree:
    """Transforms of /tf (stamped) and /tf_static, looked up by frame names at a time."""

    def __init__(self) -> None:
        self._edges: dict[tuple[str, str], list[tuple[int, np.ndarray]]] = {}

    def add(self, msg, static: bool) -> None:
        for t in msg.transforms:
            tr, q = t.transform.translation, t.transform.rotation
            T = matrix((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
            key = (t.header.frame_id.lstrip("/"), t.child_frame_id.lstrip("/"))
            self._edges.setdefault(key, []).append((-1 if static else stamp_ns(t), T))

    def lookup(self, parent: str, child: str, at_ns: int) -> np.ndarray | None:
        """T_parent_child from the latest transform of each edge at or before `at_ns` (static
        ones always), or None when the frames are not connected."""
        graph: dict[str, list[tuple[str, np.ndarray]]] = {}
        for (p, c), items in self._edges.items():
            usable = [T for t, T in sorted(items, key=lambda x: x[0]) if t <= at_ns]
            if usable:
                graph.setdefault(p, []).append((c, usable[-1]))
                graph.setdefault(c, []).append((p, np.linalg.inv(usable[-1])))
        frontier, seen = [(parent, np.eye(4))], {parent}
        while frontier:
            frame, T = frontier.pop(0)
            if frame == child:
                return T
            for nxt, T_step in graph.get(frame, []):
                if nxt not in seen:
                    seen.add(nxt)
                    frontier.append((nxt, T @ T_step))
        return None

    def __bool__(self) -> bool:
        return bool(self._edges)
