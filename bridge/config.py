"""zenoh session configs: the shipped loopback peer with this run's endpoints."""

from __future__ import annotations

import json
import socket

import zenoh

from tamp.errors import SceneError


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback(listen_port: int | None = None, connect_port: int | None = None) -> zenoh.Config:
    """A peer on 127.0.0.1, multicast scouting off, listening and / or connecting on these ports."""
    return zenoh.Config.from_json5(json.dumps(loopback_dict(listen_port, connect_port)))


def from_file(path) -> zenoh.Config:
    """A zenoh json5 config file; SceneError naming the file when zenoh refuses it."""
    try:
        return zenoh.Config.from_file(str(path))
    except Exception as exc:  # zenoh raises ZError with its parser's message
        raise SceneError(path, "(config)", f"zenoh refuses it: {exc}") from None


def with_auth(cfg: dict, user: str, password: str, dictionary_file: str | None = None) -> dict:
    """A config dict with user/password authentication added."""
    usrpwd = {"user": user, "password": password}
    if dictionary_file:
        usrpwd["dictionary_file"] = dictionary_file
    cfg.setdefault("transport", {}).setdefault("auth", {})["usrpwd"] = usrpwd
    return cfg


def loopback_dict(listen_port: int | None = None, connect_port: int | None = None) -> dict:
    cfg: dict = {"mode": "peer", "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}
    cfg["listen"] = {"endpoints": [f"tcp/127.0.0.1:{listen_port}"] if listen_port else []}
    if connect_port:
        cfg["connect"] = {"endpoints": [f"tcp/127.0.0.1:{connect_port}"]}
    return cfg
