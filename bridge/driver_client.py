"""Commands to an ARIO driver as zenoh queries with timeouts, its streams, and its presence.
zenoh types stay inside this module and the node modules.

Whoever records a run passes `on_stream` (every valid stream message, as received) and
`on_command` (every command with its reply); the robot's clock is the latest stamp on its
odometry."""

from __future__ import annotations

import itertools
import json
import logging
import sys
import threading
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np
import zenoh

from bridge.schema import Keys, MessageError, decode_cloud, decode_joint_state, decode_odometry, dumps
from tamp.errors import DriverError

log = logging.getLogger("tamp.driver_client")
REFUSED = "refused: no runtime is alive"
"""The driver's answer (spec/zenoh.md) before it sees the runtime's token; nothing moved."""
REFUSAL_RETRY_S = 3.0
MAX_CLOCK_STEP_S = 3600.0
"""An odometry stamp this far past the robot's clock is refused: one bad stamp must not throw the
run's time forward (s)."""


class DriverClient:
    """One runtime's view of one driver."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        timeout_s: float = 30.0,
        on_stream: Callable[[str, bytes, int], None] | None = None,
        on_command: Callable[[str, dict, dict | None, str | None, float], None] | None = None,
    ) -> None:
        self.session, self.keys, self.timeout_s = session, keys, timeout_s
        self.on_stream = on_stream or (lambda key, payload, stamp_ns: None)
        """(key, CDR bytes, header stamp ns) of every stream message that decoded."""
        self.on_command = on_command or (lambda key, request, reply, error, round_trip_s: None)
        self._ids = itertools.count(1)
        self._run = uuid.uuid4().hex[:8]
        self._cloud_cv = threading.Condition()
        self._clouds: dict[int, tuple] = {}
        self.rejected: dict[str, int] = {}
        """Malformed stream messages dropped, per key."""
        self.robot_stamp_ns = 0
        """The latest odometry stamp: the robot's clock (simulated time on the simulator)."""
        self.joints: dict[str, float] | None = None
        """The latest joint state: name -> position."""
        self.joint_states = 0
        """Joint states received so far."""
        self._subs = [
            session.declare_subscriber(keys.head_points, self._on_cloud),
            session.declare_subscriber(keys.wrist_points, self._on_wrist),
            session.declare_subscriber(keys.odom, self._on_odom),
            session.declare_subscriber(keys.joint_states, self._on_joints),
        ]
        self._driver_alive = threading.Event()
        self._presence = session.liveliness().declare_subscriber(keys.driver_token, self._on_driver, history=True)

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._presence.undeclare()

    @property
    def robot_time_s(self) -> float:
        return self.robot_stamp_ns / 1e9

    def _on_driver(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._driver_alive.set()
        else:
            log.warning("driver token vanished")
            self._driver_alive.clear()

    def wait_for_driver(self, timeout_s: float) -> bool:
        return self._driver_alive.wait(timeout_s)

    @property
    def driver_alive(self) -> bool:
        return self._driver_alive.is_set()

    def wait_lost(self, timeout_s: float) -> bool:
        """Whether the driver's token vanishes within `timeout_s` (a failed command may be
        answered before the token's end arrives)."""
        deadline = time.monotonic() + timeout_s
        while self._driver_alive.is_set() and time.monotonic() < deadline:
            time.sleep(0.05)
        return not self._driver_alive.is_set()

    def fresh_joints(self, after: int, timeout_s: float) -> dict[str, float] | None:
        """A joint state received after the `after`-th one, or None within the timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.joint_states > after:
                return self.joints
            time.sleep(0.05)
        return None

    def _receive(self, sample: zenoh.Sample, key: str, decode):
        """A stream message decoded, recorded as received and returned; None (logged, counted) when malformed."""
        payload = bytes(sample.payload.to_bytes())
        try:
            msg = decode(payload)
        except MessageError as exc:
            self.rejected[key] = self.rejected.get(key, 0) + 1
            log.warning("rejected a message on %s: %s", key, exc)
            return None
        self.on_stream(key, payload, msg[0])
        return msg

    def _on_odom(self, sample: zenoh.Sample) -> None:
        msg = self._receive(sample, self.keys.odom, self._decode_odometry)
        if msg is not None:
            self.robot_stamp_ns = max(self.robot_stamp_ns, msg[0])

    def _decode_odometry(self, payload: bytes) -> tuple[int, float, float, float]:
        msg = decode_odometry(payload)
        if self.robot_stamp_ns and msg[0] - self.robot_stamp_ns > MAX_CLOCK_STEP_S * 1e9:
            raise MessageError(
                f"header.stamp: {(msg[0] - self.robot_stamp_ns) / 1e9:.3g} s past the robot's clock, over "
                f"{MAX_CLOCK_STEP_S:g} s"
            )
        return msg

    def _on_joints(self, sample: zenoh.Sample) -> None:
        msg = self._receive(sample, self.keys.joint_states, decode_joint_state)
        if msg is not None:
            self.joints = dict(zip(msg[1], msg[2]))
            self.joint_states += 1

    def _on_wrist(self, sample: zenoh.Sample) -> None:
        self._receive(sample, self.keys.wrist_points, decode_cloud)

    def _on_cloud(self, sample: zenoh.Sample) -> None:
        msg = self._receive(sample, self.keys.head_points, decode_cloud)
        if msg is not None:
            stamp, _, points, rgb = msg
            with self._cloud_cv:
                self._clouds = {stamp: (points, rgb)}
                self._cloud_cv.notify_all()

    def command(self, key: str, body: dict, timeout_s: float | None = None) -> dict:
        """Send one command and wait for its reply; DriverError on timeout, no reply or ok=false.

        A driver that has not yet seen this runtime's token refuses without moving; such a
        refusal is retried, under a new id, for up to REFUSAL_RETRY_S."""
        deadline = time.monotonic() + REFUSAL_RETRY_S
        while True:
            try:
                return self._command(key, body, timeout_s)
            except DriverError as exc:
                if REFUSED not in str(exc) or time.monotonic() > deadline:
                    raise
                time.sleep(0.1)

    def _command(self, key: str, body: dict, timeout_s: float | None) -> dict:
        body = {"id": f"{self._run}-{next(self._ids)}", **body}
        timeout = timeout_s or self.timeout_s
        t0 = time.perf_counter()
        replies = self.session.get(key, payload=dumps(body), timeout=timeout)
        for reply in replies:
            if reply.ok is None:
                error = f"{key}: error reply {reply.err.payload.to_string()}"
                self.on_command(key, body, None, error, time.perf_counter() - t0)
                raise DriverError(error)
            try:
                data = json.loads(reply.ok.payload.to_bytes())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                data = exc
            if not isinstance(data, dict):
                error = f"{key}: the reply is not a JSON object ({data})"[:300]
                self.on_command(key, body, None, error, time.perf_counter() - t0)
                raise DriverError(error)
            self.on_command(key, body, data, None, time.perf_counter() - t0)
            if not data.get("ok"):
                raise DriverError(f"{key}: {data.get('error')}")
            return data
        error = f"{key}: no reply within {timeout:.0f} s (driver {'alive' if self.driver_alive else 'lost'})"
        self.on_command(key, body, None, error, time.perf_counter() - t0)
        raise DriverError(error)

    def capture(self, timeout_s: float = 10.0, attempts: int = 3) -> tuple[int, np.ndarray, np.ndarray]:
        """A fresh head cloud: its stamp (ns), (h, w, 3) optical-frame points and colours.

        A cloud published before the driver learnt of our subscription is lost (zenoh drops
        what no subscriber is matched to yet): the capture is asked again, a few times."""
        for _ in range(attempts):
            reply = self.command(self.keys.head_capture, {}, timeout_s)
            stamp = reply["stamp_ns"]
            with self._cloud_cv:
                if self._cloud_cv.wait_for(lambda: stamp in self._clouds, timeout_s / attempts):  # noqa: B023 - called here
                    return (stamp, *self._clouds[stamp])
            log.warning("the cloud of capture %s did not arrive; asking again", reply["id"])
        raise DriverError(f"{self.keys.head_points}: no cloud arrived for {attempts} captures in {timeout_s:.0f} s")


def sim_clock(session: zenoh.Session, keys: Keys) -> Callable[[], float]:
    """Simulated time from the simulated driver's truth queryable (0 when it does not answer)."""

    def now() -> float:
        for reply in session.get(keys.sim_truth, timeout=2.0):
            if reply.ok is not None:
                return float(json.loads(reply.ok.payload.to_bytes())["sim_time_s"])
        return 0.0

    return now


def sim_driver_argv(scene_path: Path, speed: float, listen_port: int | None = None, *options: str) -> list[str]:
    """The command line of the simulated driver (`tamp sim-driver`) for a scene, at `speed` times
    real time, listening on `listen_port` (None: the zenoh config among `options` says where)."""
    argv = [sys.executable, "-m", "tamp.cli", "sim-driver", str(scene_path), "--speed", str(speed)]
    return argv + (["--listen", str(listen_port)] if listen_port is not None else []) + list(options)


CHILD_DRIVER_WAIT_S = 600.0
"""How long a command waits for a driver process it started itself, s: as long as the process
lives (a loaded machine may take a minute to import and build the world), up to this."""


def wait_for_child_driver(session: zenoh.Session, keys: Keys, proc, timeout_s: float = CHILD_DRIVER_WAIT_S) -> None:
    """Wait until the driver process `proc` (a `subprocess.Popen` this program started) has
    declared its token, however busy the machine; DriverError at once if the process ends first."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in session.liveliness().get(keys.driver_token, timeout=1.0)):
            return
        code = proc.poll()
        if code is not None:
            raise DriverError(f"the simulated driver exited (code {code}) before it declared {keys.driver_token}")
        time.sleep(0.2)
    raise DriverError(f"the simulated driver did not declare {keys.driver_token} within {timeout_s:.0f} s")
