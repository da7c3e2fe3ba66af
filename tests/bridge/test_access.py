"""The shipped secure config's access-control list over real zenoh sessions (user/password
on loopback; TLS is left out because it needs site certificates): an intruder can neither
command the simulated driver nor spoof its streams, while the runtime's user can."""

from __future__ import annotations

import json
import subprocess
import time

import pytest
import zenoh

from bridge.config import free_port, loopback_dict, with_auth
from bridge.driver_client import sim_driver_argv
from bridge.schema import Keys, decode_odometry, dumps, encode_odometry
from tests.conftest import ROOT, stop_process

KEYS = Keys()


@pytest.fixture(scope="module")
def secured(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("acl")
    users = tmp / "users.txt"
    users.write_text("driver:driver-pw\nruntime:runtime-pw\nintruder:intruder-pw\n")
    acl = json.loads(zenoh.Config.from_file(str(ROOT / "configs/zenoh/secure.json5")).get_json("access_control"))
    # The simulator's truth queryable is not part of a real driver; let the runtime read it here.
    acl["rules"].append(
        {
            "id": "sim-truth",
            "messages": ["query", "reply", "declare_queryable"],
            "flows": ["egress", "ingress"],
            "permission": "allow",
            "key_exprs": ["ario/*/sim/truth"],
        }
    )
    # The sim-driver itself is this node: its own session is local, the ACL filters the remotes.
    acl["policies"][0]["rules"].append("sim-truth")
    port = free_port()
    # The driver's node routes between its clients, as a deployed router does: so an intruder's
    # puts would reach the runtime, if the ACL let them through.
    cfg = with_auth(loopback_dict(listen_port=port), "driver", "driver-pw", str(users))
    cfg["mode"] = "router"
    cfg["access_control"] = acl
    path = tmp / "driver.json5"
    path.write_text(json.dumps(cfg))
    proc = subprocess.Popen(sim_driver_argv(ROOT / "configs/scenes/a.yaml", 100, None, "--zenoh-config", str(path)))

    def session(user: str, password: str) -> zenoh.Session:
        cfg = with_auth(loopback_dict(connect_port=port), user, password)
        cfg["mode"] = "client"
        return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))

    deadline = time.time() + 30
    while True:  # a client fails at once while the driver's process is still starting
        try:
            session("runtime", "runtime-pw").close()
            break
        except zenoh.ZError:
            if time.time() > deadline:
                raise
            time.sleep(0.3)

    runtime = session("runtime", "runtime-pw")
    while time.time() < deadline and not list(runtime.liveliness().get(KEYS.driver_token, timeout=1.0)):
        time.sleep(0.2)
    token = runtime.liveliness().declare_token(KEYS.runtime_token)
    time.sleep(0.5)
    yield runtime, session
    token.undeclare()
    runtime.close()
    stop_process(proc)


def _replies(session, key, payload=b"", timeout=3.0):
    return [
        json.loads(r.ok.payload.to_bytes())
        for r in session.get(key, payload=payload, timeout=timeout)
        if r.ok is not None
    ]


def test_the_runtime_user_commands_the_driver(secured):
    runtime, _ = secured
    [reply] = _replies(runtime, KEYS.base_goto, dumps({"id": "acl-ok", "path": [[0.0, 0.02, 0.0]]}), 10.0)
    assert reply["ok"], reply


def test_an_intruder_cannot_command_the_driver(secured):
    runtime, session = secured
    intruder = session("intruder", "intruder-pw")
    try:
        before = _replies(runtime, KEYS.sim_truth)[0]["moves"]
        assert _replies(intruder, KEYS.base_goto, dumps({"id": "acl-intruder", "path": [[0.0, 0.3, 0.0]]})) == []
        assert _replies(intruder, KEYS.stop, dumps({"id": "acl-intruder-stop"})) == []
        assert _replies(runtime, KEYS.sim_truth)[0]["moves"] == before
    finally:
        intruder.close()


def test_an_intruder_cannot_spoof_the_odometry(secured):
    runtime, session = secured
    intruder = session("intruder", "intruder-pw")
    got = []
    sub = runtime.declare_subscriber(KEYS.odom, lambda s: got.append(decode_odometry(bytes(s.payload.to_bytes()))))
    try:
        for _ in range(20):
            intruder.put(KEYS.odom, encode_odometry(1, 99.0, 99.0, 0.0))
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        sub.undeclare()
        intruder.close()
    assert got, "the driver's own odometry must still arrive"
    assert all(x != 99.0 for _, x, _, _ in got)


def test_wrong_credentials_do_not_connect(secured):
    _, session = secured
    with pytest.raises(zenoh.ZError):
        s = session("runtime", "wrong")
        # Some versions open the session and only fail the link: then nothing is reachable.
        if not list(s.liveliness().get(KEYS.driver_token, timeout=2.0)):
            s.close()
            raise zenoh.ZError("no link")
        s.close()
