"""Shared fixtures: the shipped scenes and their planning problems."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCENES = sorted((ROOT / "configs" / "scenes").glob("*.yaml"))
SCENE_NAMES = [p.stem for p in SCENES]

# Planning in tests is bounded by a node budget, never by the wall clock, so a verdict does not
# depend on how busy the machine is; the time limit is only a safety net far above any budget.
BUDGET = 5000
"""Most nodes one search of a test may expand."""
SAFETY_S = 3600.0
"""The wall-clock limit tests plan with: never reached within BUDGET."""


def first_fast(values, count: int = 1) -> list:
    """Parameters for a data-driven test whose first `count` cases run in `make test-fast` and the
    rest only in `make test` (marked slow): each case exercises the same code on other data."""
    values = list(values)
    return values[:count] + [pytest.param(v, marks=pytest.mark.slow) for v in values[count:]]


def corridor_search(scene, **options):
    """The object search of a scene with fixed times and the corridor reach checker; `options` are
    `SearchOptions` fields."""
    from tamp.corridor_reach import CorridorReach
    from tamp.manipulation import ArmGeometry
    from tamp.planner import fixed_times
    from tamp.problem import build_problem
    from tamp.search_planner import ObjectSearch, SearchOptions

    problem = build_problem(scene)
    arm = ArmGeometry.from_spec(scene.robot)
    reach = CorridorReach(scene.workspace, arm, problem.robot_poses.poses)
    return ObjectSearch(problem, fixed_times(scene.robot), reach, arm, SearchOptions(**options))


@pytest.fixture(scope="session")
def scene_paths() -> dict[str, Path]:
    return {p.stem: p for p in SCENES}


@pytest.fixture(scope="session")
def problems():
    from tamp.problem import build_problem
    from tamp.world import load_scene

    return {p.stem: build_problem(load_scene(p)) for p in SCENES}


def head_view(truth, base, seed: int = 0):
    """The head camera's noisy cloud of a true scene from a base pose: (frame, T_world_optical),
    and the template a runtime would have (the target's pose unknown)."""
    import dataclasses

    import numpy as np

    from perception.render import SensorNoise, T_world_optical, camera_for, render_items

    cam = camera_for(
        truth.robot.head_camera,
        truth.workspace,
        render_items([(o.id, o.shape, o.pose) for o in truth.objects], (truth.target.shape, truth.target.pose)),
    )
    T = T_world_optical(truth.robot.head_camera, base)
    frame = cam.render(T, np.random.default_rng(seed), SensorNoise())
    return frame, T, dataclasses.replace(truth, target=dataclasses.replace(truth.target, pose=None))


def stop_process(proc: subprocess.Popen) -> None:
    """End a driver or service process the tests started: asked first, killed if it has not exited in
    10 s (its shutdown is not what the tests judge); its piped log is drained, so a full pipe cannot
    hold it up."""
    proc.terminate()
    try:
        proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
