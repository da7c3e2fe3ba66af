"""Fuzzing the wire: every command queryable of a simulated driver in its own process, and every
stream the runtime's client reads, get a few hundred seeded malformed payloads (valid messages with
one field mutated, random bytes, truncations). A refused command must leave the driver's true world
exactly as it was; a refused stream message must leave the client's state as it was; afterwards a
normal command sequence still works and no callback has died."""

from __future__ import annotations

import copy
import json
import math
import subprocess
import time

import numpy as np
import pytest
import zenoh

from bridge.config import free_port, loopback
from bridge.driver_client import DriverClient, sim_driver_argv
from bridge.schema import Keys, dumps, encode_cloud, encode_joint_state, encode_odometry
from tests.conftest import ROOT, stop_process

KEYS = Keys()
PER_KEY = 200
"""Generated payloads per key."""
HOME_RAD = [0.0, math.radians(-70), math.radians(140), math.radians(-70), 0.0]
JOINTS = ["shoulder_yaw", "shoulder_pitch", "elbow_pitch", "wrist_pitch", "wrist_roll"]
VALID = {
    KEYS.base_goto: {"path": [[0.0, 0.02, 0.0]], "timeout_s": 10.0},
    KEYS.arm_execute: {
        "joint_names": JOINTS,
        "points": [{"q": HOME_RAD, "t": 0.0}, {"q": HOME_RAD, "t": 0.2}],
        "timeout_s": 10.0,
    },
    KEYS.gripper: {"width_m": 0.08, "effort": 1.0},
    KEYS.head_capture: {},
    KEYS.stop: {"reason": "fuzz"},
}
ODD_VALUES = [
    float("nan"),
    float("inf"),
    -float("inf"),
    1e308,
    -1e308,
    1e999,
    -1.0,
    0.0,
    "1.0",
    True,
    None,
    [],
    {},
    [1.0] * 3,
]


def _leaves(data, path=()):
    """Every (path, value) in a JSON document, containers included."""
    yield path, data
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        yield from _leaves(v, (*path, k))


def _set(data, path, value):
    for k in path[:-1]:
        data = data[k]
    data[path[-1]] = value


def _mutants(body: dict, rng: np.random.Generator, n: int):
    """`n` payloads: the valid body with one field's type, sign, magnitude or length changed, a
    field removed, random bytes, or a truncation."""
    for i in range(n):
        kind = rng.integers(6)
        doc = {"id": f"fuzz-{i}", **copy.deepcopy(body)}
        leaves = [p for p, _ in _leaves(doc) if p]
        if kind == 5 or not leaves:
            raw = dumps(doc)
            yield (
                bytes(rng.integers(0, 256, int(rng.integers(0, 64)), dtype=np.uint8))
                if rng.random() < 0.5
                else raw[: int(rng.integers(0, len(raw)))]
            )
            continue
        path = leaves[int(rng.integers(len(leaves)))]
        old = doc
        for k in path[:-1]:
            old = old[k]
        old = old[path[-1]]
        if kind == 0:
            _set(doc, path, ODD_VALUES[int(rng.integers(len(ODD_VALUES)))])
        elif kind == 1 and isinstance(old, (int, float)) and not isinstance(old, bool):
            _set(doc, path, -old * float(10 ** rng.integers(0, 7)) - 1.0)
        elif kind == 2 and isinstance(old, (int, float)) and not isinstance(old, bool):
            _set(doc, path, (old + 1.0) * float(10 ** rng.integers(2, 12)))
        elif kind == 3 and isinstance(old, list):
            _set(doc, path, old * int(rng.integers(0, 3)) if rng.random() < 0.5 else old * 20_000)
        else:
            parent = doc
            for k in path[:-1]:
                parent = parent[k]
            if isinstance(parent, dict):
                del parent[path[-1]]
            else:
                _set(doc, path, "x")
        yield json.dumps(doc).encode()  # NaN and Infinity as Python writes them


def _ask(session, key, payload: bytes) -> dict:
    for reply in session.get(key, payload=payload, timeout=30.0):
        return json.loads(reply.ok.payload.to_bytes())
    raise AssertionError(f"no reply on {key}")


def _world(session) -> dict:
    truth = _ask(session, KEYS.sim_truth, b"")
    truth.pop("rejected")
    return truth


def _finite(data) -> bool:
    return all(math.isfinite(v) for _, v in _leaves(data) if isinstance(v, float))


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    port = free_port()
    log_path = tmp_path_factory.mktemp("fuzz") / "driver.log"
    with log_path.open("w") as log:
        proc = subprocess.Popen(sim_driver_argv(ROOT / "configs/scenes/a.yaml", 1000, port), stderr=log)
    session = zenoh.open(loopback(connect_port=port))
    deadline = time.time() + 30
    while time.time() < deadline and not list(session.liveliness().get(KEYS.driver_token, timeout=1.0)):
        time.sleep(0.2)
    token = session.liveliness().declare_token(KEYS.runtime_token)
    time.sleep(0.5)
    yield session, proc, log_path
    token.undeclare()
    session.close()
    stop_process(proc)


def test_refused_commands_change_nothing_and_the_driver_serves_on(driver):
    session, proc, log_path = driver
    rng = np.random.default_rng(22)
    report = {}
    for key, body in VALID.items():
        refused = accepted = 0
        for payload in _mutants(body, rng, PER_KEY):
            before = _world(session)
            reply = _ask(session, key, payload)
            after = _world(session)
            if reply.get("ok"):
                accepted += 1
                assert _finite(after), f"{key}: accepted {payload[:200]!r} and the world is no longer finite: {after}"
            else:
                refused += 1
                assert reply["error"], payload
                assert after == before, f"{key}: refused {payload[:200]!r} ({reply['error']}) but the world changed"
        report[key] = (refused, accepted)
    print("\npayloads per key (refused / accepted):", {k: f"{r}/{a}" for k, (r, a) in report.items()})
    assert all(r >= PER_KEY // 4 for r, _ in report.values()), report

    # The poisoned goal of the issue, and its kin, are refused by name.
    for path, field in [
        ([[1e308, -1e308, float("nan")]], "path.0.2"),
        ([[1e308, 0.0, 0.0]], "path.0"),
        ([[25.0, 0.0, 0.0]], "path.0"),
        ([[0.0, 0.0, 1e6]], "path.0.2"),
    ]:
        r = _ask(session, KEYS.base_goto, json.dumps({"id": f"poison-{field}", "path": path}).encode())
        assert not r["ok"] and f"base/goto: {field}:" in r["error"]
    r = _ask(
        session,
        KEYS.arm_execute,
        dumps({"id": "past-limit", "joint_names": JOINTS, "points": [{"q": [4.0, *HOME_RAD[1:]], "t": 0.0}]}),
    )
    assert not r["ok"] and "points.0.q.0" in r["error"] and "limits" in r["error"]
    r = _ask(session, KEYS.gripper, dumps({"id": "too-wide", "width_m": 0.5}))
    assert not r["ok"] and "spread" in r["error"]

    # A normal sequence through the runtime's own client still works.
    client = DriverClient(session, KEYS, timeout_s=30.0)
    try:
        odom = client.command(KEYS.base_goto, {"path": [[0.0, 0.0, 0.0]], "timeout_s": 10.0})["odom"]
        assert np.allclose(odom, [0.0, 0.0, 0.0])
        q = client.command(KEYS.arm_execute, VALID[KEYS.arm_execute])["q"]
        assert np.allclose(q, HOME_RAD, atol=1e-9)
        assert client.command(KEYS.gripper, {"width_m": 0.1, "effort": 1.0})["width_m"] == pytest.approx(0.1)
        stamp, points, _ = client.capture()
        assert points.shape == (480, 640, 3) and np.isfinite(points).all(axis=-1).sum() > 10_000
        assert client.command(KEYS.stop, {"reason": "done"})["ok"]
    finally:
        client.close()
    assert proc.poll() is None
    text = log_path.read_text()
    assert "Traceback" not in text, text[-3000:]
    assert text.count("rejected") >= sum(r for r, _ in report.values())


def _stream_mutants(keys: Keys, key: str, rng: np.random.Generator, n: int, stamp_ns: int):
    """`n` (payload, poisoned) pairs for a stream: valid messages with a field made non-finite,
    out of range or inconsistent (poisoned), valid ones with ordinary values, random bytes and
    truncations (poisoned: they do not decode)."""
    for i in range(n):
        kind = int(rng.integers(4))
        odd = float(rng.choice([np.nan, np.inf, -np.inf]))
        if key == keys.odom:
            valid = encode_odometry(stamp_ns + i, 0.1 * i, -0.1, 0.2)
            with np.errstate(invalid="ignore"):  # a heading that is not finite makes a NaN quaternion
                nan_heading = encode_odometry(stamp_ns, 0.0, 0.0, odd)
            bad = [
                encode_odometry(stamp_ns, odd, 0.0, 0.0),
                nan_heading,
                encode_odometry(stamp_ns + int(1e13 * (1 + rng.random())), 0.0, 0.0, 0.0),
            ][int(rng.integers(3))]
        elif key == keys.joint_states:
            valid = encode_joint_state(stamp_ns, JOINTS, [0.1 * i] * 5)
            bad = [
                encode_joint_state(stamp_ns, JOINTS, [0.0, odd, 0.0, 0.0, 0.0]),
                encode_joint_state(stamp_ns, JOINTS, [0.0] * 3),
            ][int(rng.integers(2))]
        else:
            pts = rng.random((4, 6, 3)).astype(np.float32)
            valid = encode_cloud(stamp_ns + i, "head_camera_optical", pts, np.zeros((4, 6, 3), np.uint8))
            bad = valid[: int(rng.integers(0, len(valid) - 1))]
        if kind == 0:
            yield valid, False
        elif kind == 1:
            yield bad, True
        elif kind == 2:
            yield bytes(rng.integers(0, 256, int(rng.integers(0, 200)), dtype=np.uint8)), True
        else:
            yield valid[: int(rng.integers(0, len(valid) - 1))], True


def test_the_runtime_drops_malformed_stream_messages_one_by_one():
    keys = Keys("fuzz")
    port = free_port()
    with zenoh.open(loopback(listen_port=port)) as listener, zenoh.open(loopback(connect_port=port)) as talker:
        seen: list[str] = []
        client = DriverClient(listener, keys, on_stream=lambda key, payload, stamp: seen.append(key))
        publishers = {
            k: talker.declare_publisher(k) for k in (keys.odom, keys.joint_states, keys.head_points, keys.wrist_points)
        }
        time.sleep(0.5)
        rng = np.random.default_rng(22)
        start_ns = 10**12
        publishers[keys.odom].put(encode_odometry(start_ns, 0.0, 0.0, 0.0))
        deadline = time.time() + 5
        while client.robot_stamp_ns == 0 and time.time() < deadline:
            time.sleep(0.01)
        report = {}
        for key, pub in publishers.items():
            refused = 0
            for payload, poisoned in _stream_mutants(keys, key, rng, PER_KEY, start_ns):
                state = (client.robot_stamp_ns, client.joints, client.rejected.get(key, 0), len(seen))
                pub.put(payload)
                deadline = time.time() + 5
                while (client.rejected.get(key, 0), len(seen)) == state[2:] and time.time() < deadline:
                    time.sleep(0.001)
                dropped = client.rejected.get(key, 0) > state[2]
                assert dropped == poisoned, (key, payload[:80])
                if dropped:
                    refused += 1
                    assert (client.robot_stamp_ns, client.joints) == state[:2]
            report[key] = refused
        print("\nstream messages dropped per key:", report)
        assert all(n > PER_KEY // 4 for n in report.values()), report
        client.close()
