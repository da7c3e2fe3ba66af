"""`tamp inspect` as a user runs it: every shipped scene, a PNG, and bad input."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.conftest import ROOT, SCENE_NAMES, first_fast


def _tamp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "tamp.cli", *args], capture_output=True, text=True, cwd=ROOT, timeout=120
    )


@pytest.mark.parametrize("name", first_fast(SCENE_NAMES))
def test_inspect_every_scene(name, tmp_path):
    png = tmp_path / f"{name}.png"
    res = _tamp("inspect", f"configs/scenes/{name}.yaml", "--png", str(png))
    assert res.returncode == 0, res.stderr
    n_ht = int(re.search(r"N_HT = (\d+)", res.stdout).group(1))
    assert n_ht > 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(start)" in res.stdout and "0.0%" in res.stdout  # nothing is revealed from where HT was built


def test_bad_scene_exits_2_with_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        (ROOT / "configs/scenes/g.yaml")
        .read_text()
        .replace("radius: 0.033, height: 0.22", "radius: 0.033, height: 0.22, colour: red", 1)
    )
    res = _tamp("inspect", str(bad))
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "objects[0].shape.colour" in lines[0] and "not a known key" in lines[0]
