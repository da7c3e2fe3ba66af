"""A generalisation suite: seeded random cells and object sets that no rule of the planner or the
runtime was tuned on.

Each draw is a cell of its own size and height with 3-8 objects of every shape class (bottles,
boxes, convex prisms) and a small target; the objects' arrangement is then drawn by the scene's
placement rules (`tamp.placement`, thesis 5.2: gaps of 3-6 cm, the target hidden from the start
pose), as for the shipped scenes' trials. The same index and seed give the same scene.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tamp.errors import TampError
from tamp.geometry import Box, Cylinder, Pose2, Prism, Shape, is_convex_ccw
from tamp.robot_file import RobotSpec
from tamp.world import Placement, Scene, SceneObject, Target, Workspace


@dataclass(frozen=True)
class SuiteRanges:
    """What the suite draws from (uniformly)."""

    width_m: tuple[float, float] = (0.30, 0.70)
    """Inner width of the cell (across the robot's view), m."""
    depth_m: tuple[float, float] = (0.25, 0.50)
    """Inner depth, from the opening to the back board, m."""
    height_m: tuple[float, float] = (0.28, 0.45)
    """Inner height, floor board to top board, m."""
    floor_m: tuple[float, float] = (0.85, 1.00)
    """Height of the floor board's top above the room floor, m: where ARIO can work. Its arm grasps
    with the gripper's centre at 0.94-1.20 m (`arm.grasp_z_range_m`), a few centimetres above the
    floor; its head camera measures every bound of a cell with its floor at 0.6-1.0 m, and above
    that takes the top board's from the scene file (tests/perception/test_cell_heights.py)."""
    objects: tuple[int, int] = (3, 8)
    """Number of objects, inclusive."""
    target_width_m: tuple[float, float] = (0.03, 0.05)
    """The target's width (a cylinder's diameter, a box's side), m."""
    gap_m: tuple[float, float] = (0.03, 0.06)
    """Free distance between neighbouring footprints (the placement rule), m."""


FRONT_X_M = 0.635
"""The cell's opening, in front of the robot's start (the robot file's d_wr_m away), m."""


MAX_DRAWS = 20
"""Cells and object sets drawn for one index before the suite gives up on it."""


def suite_scene(robot: RobotSpec, index: int, seed: int = 0, ranges: SuiteRanges = SuiteRanges()) -> Scene:
    """Draw `index` of the suite for `seed`: a cell and its objects (drawn again while the objects'
    footprints would cover more than 45% of the floor), the arrangement left to the placement rules."""
    rng = np.random.default_rng([seed, index, 7919])
    for _ in range(MAX_DRAWS):
        scene = _draw(robot, index, seed, ranges, rng)
        ws = scene.workspace
        floor = (ws.max_m[0] - ws.min_m[0]) * (ws.max_m[1] - ws.min_m[1])
        if sum(_area(o.shape) for o in scene.objects) <= 0.45 * floor:
            return scene
    raise TampError(f"suite draw {index} (seed {seed}): no object set fits its cell in {MAX_DRAWS} draws")


def _draw(robot: RobotSpec, index: int, seed: int, ranges: SuiteRanges, rng: np.random.Generator) -> Scene:
    # Whole voxels (1 cm) in every extent, the cell centred on the robot's start.
    half_cm = int(round(float(rng.uniform(*ranges.width_m)) * 50))
    depth_cm, height_cm = (int(round(float(rng.uniform(*r)) * 100)) for r in (ranges.depth_m, ranges.height_m))
    width, depth, height = half_cm / 50, depth_cm / 100, height_cm / 100
    floor = round(float(rng.uniform(*ranges.floor_m)), 3)
    ws = Workspace(
        (FRONT_X_M, -half_cm / 100, floor),
        (round(FRONT_X_M + depth, 3), half_cm / 100, round(floor + height, 3)),
        0.01,
    )
    n = int(rng.integers(ranges.objects[0], ranges.objects[1] + 1))
    tallest = height - 0.03
    objects = []
    for k in range(n):
        kind = ("bottle", "box", "prism")[k % 3] if k < 3 else str(rng.choice(["bottle", "box", "prism"]))
        shape = _object_shape(kind, rng, tallest)
        objects.append(SceneObject(f"{kind}_{k + 1}", shape, _middle(ws)))
    tw = float(rng.uniform(*ranges.target_width_m))
    th = round(float(rng.uniform(0.08, min(0.15, tallest))), 3)
    target_shape: Shape = (
        Cylinder(round(tw / 2, 4), th) if rng.uniform() < 0.5 else Box((round(tw, 3), round(tw, 3), th))
    )
    return Scene(
        name=f"random-{seed}-{index}",
        description=(
            f"suite draw {index} of seed {seed}: a {width * 100:.0f} x {depth * 100:.0f} x {height * 100:.0f} cm "
            f"cell at {floor:.2f} m, {n} objects"
        ),
        workspace=ws,
        robot=robot,
        objects=tuple(objects),
        target=Target(target_shape, None),
        placement=Placement(gap_m=ranges.gap_m, target_hidden=True, jitter_m=0.0),
    )


def _object_shape(kind: str, rng: np.random.Generator, tallest_m: float) -> Shape:
    h = round(float(rng.uniform(0.10, min(0.25, tallest_m))), 3)
    if kind == "bottle":
        return Cylinder(round(float(rng.uniform(0.025, 0.045)), 4), h)
    if kind == "box":
        return Box((round(float(rng.uniform(0.04, 0.12)), 3), round(float(rng.uniform(0.05, 0.20)), 3), h))
    # A convex prism: vertices on an ellipse at sorted angles are convex and counter-clockwise.
    a, b = (float(rng.uniform(0.035, 0.08)) for _ in range(2))
    m = int(rng.integers(4, 7))
    angles = np.sort(rng.uniform(0, 2 * math.pi, m))
    while np.max(np.diff(np.append(angles, angles[0] + 2 * math.pi))) > 0.6 * math.pi:  # not a sliver
        angles = np.sort(rng.uniform(0, 2 * math.pi, m))
    footprint = tuple((round(a * math.cos(t), 4), round(b * math.sin(t), 4)) for t in angles)
    if not is_convex_ccw(np.asarray(footprint)):
        return Box((round(2 * a, 3), round(2 * b, 3), h))
    return Prism(h, footprint)


def _area(shape: Shape) -> float:
    if isinstance(shape, Cylinder):
        return math.pi * shape.radius_m**2
    poly = shape.local_polygon()
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))))


def _middle(ws: Workspace) -> Pose2:
    return Pose2((ws.min_m[0] + ws.max_m[0]) / 2, (ws.min_m[1] + ws.max_m[1]) / 2, 0.0)
