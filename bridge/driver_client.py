"""Commands to an ARIO driver as zenoh queries with timeouts, the head cloud stream, and the
driver's presence. zenoh types stay inside this module and the node modules."""

from __future__ import annotations

import itertools
import json
import logging
import threading
import uuid

import numpy as np
import zenoh

from bridge.schema import Keys, MessageError, decode_cloud, dumps
from tamp.errors import DriverError

log = logging.getLogger("tamp.driver_client")


class DriverClient:
    """One runtime's view of one driver."""

    def __init__(self, session: zenoh.Session, keys: Keys, timeout_s: float = 30.0) -> None:
        self.session, self.keys, self.timeout_s = session, keys, timeout_s
        self._ids = itertools.count(1)
        self._run = uuid.uuid4().hex[:8]
        self._cloud_cv = threading.Condition()
        self._clouds: dict[int, tuple] = {}
        self.rejected_clouds = 0
        self._sub = session.declare_subscriber(keys.head_points, self._on_cloud)
        self._driver_alive = threading.Event()
        self._presence = session.liveliness().declare_subscriber(keys.driver_token, self._on_driver, history=True)

    def close(self) -> None:
        self._sub.undeclare()
        self._presence.undeclare()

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

    def _on_cloud(self, sample: zenoh.Sample) -> None:
        try:
            stamp, _, points, rgb = decode_cloud(bytes(sample.payload.to_bytes()))
        except MessageError as exc:
            self.rejected_clouds += 1
            log.warning("rejected a head cloud: %s", exc)
            return
        with self._cloud_cv:
            self._clouds = {stamp: (points, rgb)}
            self._cloud_cv.notify_all()

    def command(self, key: str, body: dict, timeout_s: float | None = None) -> dict:
        """Send one command and wait for its reply; DriverError on timeout, no reply or ok=false."""
        body = {"id": f"{self._run}-{next(self._ids)}", **body}
        timeout = timeout_s or self.timeout_s
        replies = self.session.get(key, payload=dumps(body), timeout=timeout)
        for reply in replies:
            if reply.ok is None:
                raise DriverError(f"{key}: error reply {reply.err.payload.to_string()}")
            data = json.loads(reply.ok.payload.to_bytes())
            if not data.get("ok"):
                raise DriverError(f"{key}: {data.get('error')}")
            return data
        raise DriverError(f"{key}: no reply within {timeout:.0f} s (driver {'alive' if self.driver_alive else 'lost'})")

    def capture(self, timeout_s: float = 10.0) -> tuple[np.ndarray, np.ndarray]:
        """A fresh head cloud: (h, w, 3) optical-frame points and colours."""
        reply = self.command(self.keys.head_capture, {}, timeout_s)
        stamp = reply["stamp_ns"]
        with self._cloud_cv:
            if not self._cloud_cv.wait_for(lambda: stamp in self._clouds, timeout_s):
                raise DriverError(f"{self.keys.head_points}: the cloud of capture {reply['id']} did not arrive in {timeout_s:.0f} s")
            return self._clouds[stamp]
