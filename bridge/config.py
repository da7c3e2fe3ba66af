"""zenoh session configs: the shipped loopback peer with this run's endpoints."""

from __future__ import annotations

import json
import socket

import zenoh


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback(listen_port: int | None = None, connect_port: int | None = None) -> zenoh.Config:
    """A peer on 127.0.0.1, multicast scouting off, listening and / or connecting on these ports."""
    cfg: dict = {"mode": "peer", "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}}}
    cfg["listen"] = {"endpoints": [f"tcp/127.0.0.1:{listen_port}"] if listen_port else []}
    if connect_port:
        cfg["connect"] = {"endpoints": [f"tcp/127.0.0.1:{connect_port}"]}
    return zenoh.Config.from_json5(json.dumps(cfg))
