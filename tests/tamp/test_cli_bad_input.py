"""Every reader of a user file and every numeric option, given what a user may hand it by mistake:
one line naming the file (or option), the field and the rule, exit 2, no traceback."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.writer import Writer

from tests.conftest import ROOT

BINARY = bytes(range(128, 256)) * 8
"""Not UTF-8 from its first byte."""


def _mcap(data: bytes) -> bytes:
    """A valid MCAP file whose one /tamp/config message is `data`."""
    f = io.BytesIO()
    w = Writer(f)
    w.start()
    channel = w.register_channel("/tamp/config", "json", w.register_schema("tamp/config", "jsonschema", b"{}"))
    w.add_message(channel, log_time=1, publish_time=1, data=data)
    w.finish()
    return f.getvalue()


def _scene_with_binary_robot(tmp: Path) -> str:
    (tmp / "robot.yaml").write_bytes(BINARY)
    robot_line = next(line for line in A_SCENE.splitlines() if line.startswith("robot:"))
    return A_SCENE.replace(robot_line, f"robot: {tmp / 'robot.yaml'}")


A_SCENE = (ROOT / "configs/scenes/a.yaml").read_text()
STATE_ELSEWHERE = '{"world": {"objects": {"nowhere": [0, 0, 0]}}, "sim_time_s": 0}'
CASES = {
    # case: (file to write in the scratch directory and its content, the command ({f} is that
    # file), what the one line must say)
    "binary scene": (("s.yaml", BINARY), ["plan", "{f}"], ["s.yaml", "not UTF-8"]),
    "binary scene, inspect": (("s.yaml", BINARY), ["inspect", "{f}"], ["s.yaml", "not UTF-8"]),
    "empty scene": (("s.yaml", ""), ["plan", "{f}"], ["s.yaml", "(document)", "empty"]),
    "a list, not a scene": (("s.yaml", "- 1\n- 2\n"), ["plan", "{f}"], ["(document)", "mapping"]),
    "nested too deep": (("s.yaml", "[" * 100_000), ["plan", "{f}"], ["(document)", "nests deeper"]),
    "scene cut short": (("s.yaml", A_SCENE[:300]), ["plan", "{f}"], ["s.yaml", "is required"]),
    "binary robot file": (("s.yaml", _scene_with_binary_robot), ["plan", "{f}"], ["robot.yaml", "not UTF-8"]),
    "binary log": (("r.mcap", BINARY), ["replan", "{f}"], ["r.mcap", "not a readable MCAP"]),
    "empty log": (("r.mcap", b""), ["replan", "{f}"], ["r.mcap", "not a readable MCAP"]),
    "log message not JSON": (
        ("r.mcap", _mcap(b"\x00{not json")),
        ["replan", "{f}"],
        ["r.mcap", "/tamp/config", "not JSON"],
    ),
    "log message without its fields": (("r.mcap", _mcap(b"{}")), ["replan", "{f}"], ["r.mcap", "lacks a field"]),
    "binary driver state": (
        ("st.json", BINARY),
        ["sim-driver", "configs/scenes/a.yaml", "--state", "{f}"],
        ["st.json", "not a driver state"],
    ),
    "driver state of another scene": (
        ("st.json", STATE_ELSEWHERE),
        ["sim-driver", "configs/scenes/a.yaml", "--state", "{f}"],
        ["st.json", "world.objects", "nowhere"],
    ),
    "time limit below zero": (
        None,
        ["plan", "configs/scenes/a.yaml", "--time-limit", "-5"],
        ["--time-limit", "positive"],
    ),
    "time limit nan": (None, ["bench", "--time-limit", "nan"], ["--time-limit", "positive"]),
    "no trials": (None, ["bench", "--trials", "0"], ["--trials"]),
    "no jobs": (None, ["bench", "--jobs", "0"], ["--jobs"]),
    "reveal area below zero": (
        None,
        ["plan", "configs/scenes/a.yaml", "--reveal-min-area", "-0.001"],
        ["--reveal-min-area", "0 to 0.01"],
    ),
    "reveal area over zenoh": (
        None,
        ["bench", "--via", "zenoh", "--reveal-min-area", "0"],
        ["--via", "reveal rule"],
    ),
    "random suite with a scene": (
        None,
        ["bench", "configs/scenes/a.yaml", "--suite", "random"],
        ["--suite", "draws its own cells"],
    ),
    "no budget": (None, ["replan", "x.mcap", "--max-expansions", "0"], ["--max-expansions"]),
    "simulation speed zero": (None, ["simulate", "configs/scenes/a.yaml", "--speed", "0"], ["--speed", "positive"]),
    "driver speed nan": (None, ["sim-driver", "configs/scenes/a.yaml", "--speed", "nan"], ["--speed", "positive"]),
}


SLOW_CASES = {
    "empty log",
    "log message not JSON",
    "log message without its fields",
    "driver state of another scene",
    "simulation speed zero",
    "no budget",
    "nested too deep",
}
"""Cases that start the heavier subcommands (replan, sim-driver, bench) or parse a deep file: one
of each kind runs in `make test-fast`, all in `make test`."""


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in SLOW_CASES else c for c in CASES])
def test_bad_input_is_one_line_and_exit_2(case, tmp_path):
    file, args, expected = CASES[case]
    if file is not None:
        name, content = file
        content = content(tmp_path) if callable(content) else content
        path = tmp_path / name
        path.write_bytes(content) if isinstance(content, bytes) else path.write_text(content)
        args = [a.format(f=path) for a in args]
    res = subprocess.run(
        [sys.executable, "-m", "tamp.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "WARNING" not in ln]
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr[-2000:]
    assert len(lines) == 1 and all(e in lines[0] for e in expected), res.stderr


def test_binary_on_stdin_is_one_line_and_exit_2():
    res = subprocess.run(
        [sys.executable, "-m", "tamp.cli", "plan", "-"], input=BINARY, capture_output=True, cwd=ROOT, timeout=120
    )
    err = res.stderr.decode()
    assert res.returncode == 2 and "Traceback" not in err
    assert "<stdin>" in err and "not UTF-8" in err and len(err.strip().splitlines()) == 1
