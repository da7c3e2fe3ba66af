"""Shared fixtures: the shipped scenes and their planning problems."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "configs" / "scenes").glob("*.yaml"))
SCENE_NAMES = [p.stem for p in SCENES]


@pytest.fixture(scope="session")
def scene_paths() -> dict[str, Path]:
    return {p.stem: p for p in SCENES}


@pytest.fixture(scope="session")
def problems():
    from tamp.problem import build_problem
    from tamp.world import load_scene

    return {p.stem: build_problem(load_scene(p)) for p in SCENES}
