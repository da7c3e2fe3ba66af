"""The simulated driver over real zenoh sessions on loopback, in a separate process."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import numpy as np
import pytest
import zenoh

from bridge.config import free_port, loopback
from bridge.driver_client import sim_driver_argv
from bridge.schema import (
    Keys,
    MessageError,
    decode_cloud,
    decode_joint_state,
    decode_odometry,
    dumps,
    encode_cloud,
    encode_joint_state,
    encode_odometry,
    parse_request,
)
from tests.conftest import ROOT, stop_process

KEYS = Keys()


@pytest.fixture(scope="module")
def driver():
    port = free_port()
    proc = subprocess.Popen(
        sim_driver_argv(ROOT / "configs/scenes/a.yaml", 100, port), stderr=subprocess.PIPE, text=True
    )
    session = zenoh.open(loopback(connect_port=port))
    deadline = time.time() + 30
    while time.time() < deadline and not list(session.liveliness().get(KEYS.driver_token, timeout=1.0)):
        time.sleep(0.2)
    yield session, proc
    session.close()
    stop_process(proc)


def _ask(session, key, payload: bytes) -> dict:
    for reply in session.get(key, payload=payload, timeout=10.0):
        return json.loads(reply.ok.payload.to_bytes())
    raise AssertionError(f"no reply on {key}")


def _truth(session) -> dict:
    return _ask(session, KEYS.sim_truth, b"")


def test_commands_are_refused_while_no_runtime_is_alive(driver):
    session, _ = driver
    r = _ask(session, KEYS.base_goto, dumps({"id": "no-runtime-1", "path": [[0.0, 0.1, 0.0]]}))
    assert r["ok"] is False and "no runtime" in r["error"]
    assert _truth(session)["moves"] == 0


def test_a_repeated_id_gets_the_first_reply_and_does_not_move_twice(driver):
    session, _ = driver
    token = session.liveliness().declare_token(KEYS.runtime_token)
    time.sleep(0.5)
    try:
        before = _truth(session)["moves"]
        body = dumps({"id": "goto-once", "path": [[0.0, 0.05, 0.0]], "timeout_s": 10})
        first = _ask(session, KEYS.base_goto, body)
        second = _ask(session, KEYS.base_goto, body)
        assert first["ok"] and first == second
        assert abs(first["odom"][1] - 0.05) < 1e-9
        assert _truth(session)["moves"] == before + 1
    finally:
        token.undeclare()


@pytest.mark.parametrize(
    "payload,expected",
    [
        (b"{not json", "not JSON"),
        (dumps({"id": "bad-path", "path": "here"}), "path"),
        (dumps({"path": [[0, 0, 0]]}), "id"),
        (b"x" * (2 << 20), "over the"),
    ],
)
def test_malformed_requests_are_rejected_and_the_driver_lives_on(driver, payload, expected):
    session, proc = driver
    before = _truth(session)["rejected"]
    r = _ask(session, KEYS.base_goto, payload)
    assert r["ok"] is False and expected in r["error"]
    assert _truth(session)["rejected"] == before + 1 and proc.poll() is None


def test_odometry_streams_as_cdr(driver):
    session, _ = driver
    got = []
    sub = session.declare_subscriber(KEYS.odom, lambda s: got.append(decode_odometry(bytes(s.payload.to_bytes()))))
    time.sleep(1.0)
    sub.undeclare()
    assert len(got) >= 5  # 20 Hz


def test_cdr_round_trip_and_truncation():
    assert decode_odometry(encode_odometry(42, 1.0, -2.0, 0.5)) == (42, 1.0, -2.0, pytest.approx(0.5))
    pts = np.random.default_rng(0).random((4, 5, 3)).astype(np.float32)
    rgb = (np.random.default_rng(1).random((4, 5, 3)) * 255).astype(np.uint8)
    stamp, frame, p2, c2 = decode_cloud(encode_cloud(7, "head", pts, rgb))
    assert stamp == 7 and frame == "head" and np.array_equal(p2, pts) and np.array_equal(c2, rgb)
    with pytest.raises(MessageError, match="malformed"):
        decode_cloud(encode_cloud(7, "head", pts, rgb)[:60])
    with pytest.raises(MessageError):
        parse_request("gripper/command", dumps({"id": "g", "width_m": -1}))


def test_a_cloud_loses_its_infinite_points_only():
    pts = np.ones((2, 3, 3), np.float32)
    pts[0, 1, 2] = np.inf
    pts[1, 2] = np.nan  # no return: a normal depth pixel
    _, _, got, _ = decode_cloud(encode_cloud(7, "head", pts, np.zeros((2, 3, 3), np.uint8)))
    finite = np.isfinite(got).all(axis=-1)
    assert finite.tolist() == [[True, False, True], [True, True, False]]
    assert np.isnan(got[~finite]).all() and (got[finite] == 1.0).all()


@pytest.mark.parametrize(
    "decode,msg,field",
    [
        (decode_odometry, encode_odometry(1, float("nan"), 0.0, 0.0), "pose"),
        (decode_odometry, encode_odometry(1, 0.0, float("inf"), 0.0), "pose"),
        (decode_joint_state, encode_joint_state(1, ["a", "b"], [0.0]), "position"),
        (decode_joint_state, encode_joint_state(1, ["a"], [float("nan")]), "position"),
    ],
    ids=["odom-nan", "odom-inf", "joints-short", "joints-nan"],
)
def test_stream_messages_with_numbers_that_are_not_finite_are_refused(decode, msg, field):
    with pytest.raises(MessageError, match=field):
        decode(msg)


def test_a_composed_heading_goes_on_the_wire_as_an_angle():
    from bridge.schema import CommandBounds, waypoint

    # A base correction composes target + odometry - measured: 362.1 deg is a turn of 2.1 deg.
    x, y, yaw = waypoint(0.1, -0.2, 362.1)
    assert (x, y) == (0.1, -0.2) and yaw == pytest.approx(np.radians(2.1))
    assert waypoint(0.0, 0.0, -190.0)[2] == pytest.approx(np.radians(170.0))
    bounds = CommandBounds(("j",), (-1.0,), (1.0,), 0.11)
    parse_request("base/goto", dumps({"id": "turned", "path": [waypoint(0.0, 0.0, 362.1)]}), bounds)
    with pytest.raises(MessageError, match="path.0.2"):
        parse_request("base/goto", dumps({"id": "unwrapped", "path": [[0.0, 0.0, np.radians(362.1)]]}), bounds)


def test_a_command_waits_for_its_own_driver_until_it_ends_not_for_a_fixed_time():
    from bridge.driver_client import wait_for_child_driver
    from bridge.schema import Keys
    from tamp.errors import DriverError

    port = free_port()
    # A "driver" that takes 12 s to come up (longer than a lost driver is waited for), then dies
    # without declaring its token: the wait lasts as long as the process lives, then names its end.
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(12); raise SystemExit(3)"])
    try:
        with zenoh.open(loopback(listen_port=port)) as session:
            start = time.monotonic()
            with pytest.raises(DriverError, match=r"exited \(code 3\)"):
                wait_for_child_driver(session, Keys("ario"), proc)
            assert time.monotonic() - start >= 11.0
    finally:
        proc.kill()
        proc.wait()
