"""The planner's world model: the workspace voxel grid, scenes and their loader (the robot file is
`tamp.robot_file`).

Files are validated by pydantic models (unknown keys rejected, numbers finite, sizes positive)
and by the cross-field rules of `spec/scene-format.md`; a broken rule raises one `SceneError`
naming the file, the field and the rule. What comes out are frozen, hashable values.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, ValidationError, field_validator

from tamp.config_files import (
    PositiveFloat,
    StrictModel,
    read_yaml,
    require_mapping,
    scene_error_from_pydantic,
)
from tamp.errors import SceneError
from tamp.footprint_distance import footprint_distance
from tamp.geometry import (
    Box,
    Cylinder,
    Pose2,
    Prism,
    Shape,
    canonical_pose,
    footprint_polygon,
    footprint_reach_m,
    footprint_vertices,
    is_convex_ccw,
)
from tamp.robot_file import RobotSpec, load_robot, with_reveal_min_area, with_side_poses

SCENE_FORMAT = "tamp-scene/1"
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
BOARD_THICKNESS_M = 0.02
"""The shelf's boards around a cell, m (the renderer and the collision checker both use them)."""


# ---------------------------------------------------------------------------------------------
# Workspace


@dataclass(frozen=True)
class Workspace:
    """The shelf cell, an axis-aligned cuboid divided into voxels (thesis 3.1)."""

    min_m: tuple[float, float, float]
    """Lower corner (x shallow bound, y right bound, z floor), global frame."""
    max_m: tuple[float, float, float]
    """Upper corner (x deep bound, y left bound, z ceiling)."""
    voxel_m: float = 0.01
    """Edge of a cubic voxel."""

    @functools.cached_property  # a frozen, slot-less dataclass: the search asks it per placement
    def shape(self) -> tuple[int, int, int]:
        """Voxel counts along x, y, z."""
        return tuple(int(round((hi - lo) / self.voxel_m)) for lo, hi in zip(self.min_m, self.max_m))  # type: ignore[return-value]

    def centres(self, axis: int) -> np.ndarray:
        """Voxel centre coordinates along one axis."""
        n = self.shape[axis]
        return self.min_m[axis] + (np.arange(n) + 0.5) * self.voxel_m

    def cell_xy(self) -> np.ndarray:
        """Centres of the floor cells, shape (nx, ny, 2)."""
        x, y = np.meshgrid(self.centres(0), self.centres(1), indexing="ij")
        return np.stack([x, y], axis=-1)

    def layers_below(self, height_m: float) -> int:
        """How many voxel layers have their centre below `height_m` above the floor."""
        return max(0, min(self.shape[2], int(math.ceil(height_m / self.voxel_m - 0.5 - 1e-9))))

    def boards(
        self, thickness_m: float = BOARD_THICKNESS_M
    ) -> list[tuple[tuple[float, float, float], tuple[float, float, float]]]:
        """The boards around the cell as (min, max) corners: floor, top, left, right and back; the front is open."""
        (x0, y0, z0), (x1, y1, z1) = self.min_m, self.max_m
        t = thickness_m
        return [
            ((x0, y0 - t, z0 - t), (x1 + t, y1 + t, z0)),  # floor
            ((x0, y0 - t, z1), (x1 + t, y1 + t, z1 + t)),  # top
            ((x0, y1, z0 - t), (x1 + t, y1 + t, z1 + t)),  # left
            ((x0, y0 - t, z0 - t), (x1 + t, y0, z1 + t)),  # right
            ((x1, y0 - t, z0 - t), (x1 + t, y1 + t, z1 + t)),  # back
        ]

    def cell_centre(self, ix: int, iy: int) -> tuple[float, float]:
        return (
            round(self.min_m[0] + (ix + 0.5) * self.voxel_m, 6),
            round(self.min_m[1] + (iy + 0.5) * self.voxel_m, 6),
        )


# ---------------------------------------------------------------------------------------------
# Scene


def inside_workspace(workspace: Workspace, shape: Shape, pose: Pose2, margin_m: float = 0.0) -> bool:
    """The footprint fits between the boards, `margin_m` clear of them."""
    m = margin_m
    if isinstance(shape, Cylinder):
        r = shape.radius_m
        lo, hi = (pose.x_m - r, pose.y_m - r), (pose.x_m + r, pose.y_m + r)
    else:
        # Well inside by the farthest vertex's distance (and a nanometre for the rounding of the
        # vertices' rotation): the vertices' test below would say so too.
        r = footprint_reach_m(shape) + 1e-9
        if (
            workspace.min_m[0] + m <= pose.x_m - r
            and workspace.min_m[1] + m <= pose.y_m - r
            and pose.x_m + r <= workspace.max_m[0] - m
            and pose.y_m + r <= workspace.max_m[1] - m
        ):
            return True
        poly = footprint_vertices(shape, pose)
        xs, ys = [p[0] for p in poly], [p[1] for p in poly]
        lo, hi = (min(xs), min(ys)), (max(xs), max(ys))
    return (
        workspace.min_m[0] + m <= lo[0]
        and workspace.min_m[1] + m <= lo[1]
        and hi[0] <= workspace.max_m[0] - m
        and hi[1] <= workspace.max_m[1] - m
    )


@dataclass(frozen=True)
class SceneObject:
    """A visible object: an id, its shape and its pose."""

    id: str
    shape: Shape
    pose: Pose2


@dataclass(frozen=True)
class Target:
    """The hidden target: shape known a priori; the true pose only for simulation and scoring."""

    shape: Shape
    pose: Pose2 | None = None


@dataclass(frozen=True)
class Placement:
    """How benchmarks re-place the objects for each trial (thesis 5.2)."""

    gap_m: tuple[float, float] = (0.03, 0.04)
    """Range of the free distance between neighbouring footprints."""
    target_hidden: bool = True
    """The target is hidden from the start pose and every object is at least partly visible."""
    jitter_m: float = 0.0
    """When positive: move each object at most this far from its pose in the file (keeping the
    scene's arrangement) instead of re-drawing the whole arrangement."""


@dataclass(frozen=True)
class Scene:
    """A shelf cell with objects and a target, in the global frame of spec/scene-format.md."""

    name: str
    description: str
    robot: RobotSpec
    workspace: Workspace
    objects: tuple[SceneObject, ...]
    target: Target
    placement: Placement | None = None
    source: Path | None = None

    def object_index(self, object_id: str) -> int:
        for i, obj in enumerate(self.objects):
            if obj.id == object_id:
                return i
        raise KeyError(object_id)

    def with_reveal_min_area(self, area_m2: float) -> Scene:
        """The scene planned under another reveal rule (0: the thesis's one voxel)."""
        return replace(self, robot=with_reveal_min_area(self.robot, area_m2))

    def with_side_poses(self, offset_m: float) -> Scene:
        """The scene planned with robot pose candidates this far beside the cell (0: the thesis's only)."""
        return replace(self, robot=with_side_poses(self.robot, offset_m))


class _CylinderModel(StrictModel):
    type: Literal["cylinder"]
    radius: PositiveFloat
    height: PositiveFloat


class _BoxModel(StrictModel):
    type: Literal["box"]
    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class _PrismModel(StrictModel):
    type: Literal["prism"]
    height: PositiveFloat
    footprint: tuple[tuple[float, float], ...]


_ShapeModel = Annotated[_CylinderModel | _BoxModel | _PrismModel, Field(discriminator="type")]


class _ObjectModel(StrictModel):
    id: str = Field(min_length=1)
    shape: _ShapeModel
    pose: tuple[float, float, float]


class _TargetModel(StrictModel):
    shape: _ShapeModel
    pose: tuple[float, float, float] | None = None


class _WorkspaceModel(StrictModel):
    min: tuple[float, float, float]
    max: tuple[float, float, float]
    voxel: PositiveFloat = 0.01


class _PlacementModel(StrictModel):
    gap: tuple[float, float] = (0.03, 0.04)
    target_hidden: bool = True
    jitter: float = Field(0.0, ge=0)

    @field_validator("gap")
    @classmethod
    def _gap_range(cls, v: tuple[float, float]) -> tuple[float, float]:
        if not (0 <= v[0] <= v[1]):
            raise ValueError("must be [low, high] with 0 <= low <= high")
        return v


class _SceneModel(StrictModel):
    format: str
    name: str = Field(min_length=1)
    description: str = ""
    robot: str
    workspace: _WorkspaceModel
    objects: tuple[_ObjectModel, ...] = ()
    target: _TargetModel
    placement: _PlacementModel | None = None

    @field_validator("format")
    @classmethod
    def _known_format(cls, v: str) -> str:
        if v != SCENE_FORMAT:
            raise ValueError(f"unknown format {v!r}; this version reads {SCENE_FORMAT!r}")
        return v


def load_scene(path: str | Path) -> Scene:
    """Load and validate a `tamp-scene/1` file."""
    path = Path(path)
    return scene_from_dict(read_yaml(path), path)


def scene_from_dict(
    data: Any, source: str | Path, base_dir: Path | None = None, robot: RobotSpec | None = None
) -> Scene:
    """Validate scene data (as parsed from YAML or JSON); `source` names it in errors. `robot`,
    when given, is the loaded robot file the data's `robot` names (it is not read again)."""
    source_path = Path(source)
    require_mapping(data, source_path)
    try:
        model = _SceneModel.model_validate(data)
    except ValidationError as exc:
        raise scene_error_from_pydantic(source_path, exc) from None

    if robot is None:
        robot_path = _resolve_robot(model.robot, base_dir or source_path.parent)
        if not robot_path.is_file():
            raise SceneError(source_path, "robot", f"robot file {robot_path} does not exist")
        robot = load_robot(robot_path)

    ws = model.workspace
    for axis, name in enumerate("xyz"):
        if not ws.min[axis] < ws.max[axis]:
            raise SceneError(source_path, f"workspace.min[{axis}]", f"must be below workspace.max[{axis}] ({name})")
        extent = (ws.max[axis] - ws.min[axis]) / ws.voxel
        if abs(extent - round(extent)) > 1e-6:
            raise SceneError(source_path, "workspace.voxel", f"must divide the workspace's {name} extent")
    workspace = Workspace(tuple(ws.min), tuple(ws.max), ws.voxel)  # type: ignore[arg-type]

    objects: list[SceneObject] = []
    seen_ids: set[str] = set()
    for i, obj in enumerate(model.objects):
        field = f"objects[{i}]"
        if obj.id in seen_ids:
            raise SceneError(source_path, f"{field}.id", f"id {obj.id!r} is not unique")
        seen_ids.add(obj.id)
        shape = _shape_from_model(obj.shape, source_path, f"{field}.shape")
        pose = canonical_pose(*obj.pose)
        _check_inside(workspace, shape, pose, source_path, field)
        objects.append(SceneObject(obj.id, shape, pose))
    for i, a in enumerate(objects):
        for j in range(i + 1, len(objects)):
            b = objects[j]
            if footprint_distance(a.shape, a.pose, b.shape, b.pose) <= 0.0:
                raise SceneError(source_path, f"objects[{j}].pose", f"{b.id!r} overlaps {a.id!r}")

    target_shape = _shape_from_model(model.target.shape, source_path, "target.shape")
    target_pose = None
    if model.target.pose is not None:
        target_pose = canonical_pose(*model.target.pose)
        _check_inside(workspace, target_shape, target_pose, source_path, "target")
        for obj in objects:
            if footprint_distance(target_shape, target_pose, obj.shape, obj.pose) <= 0.0:
                raise SceneError(source_path, "target.pose", f"the target overlaps {obj.id!r}")
    elif target_shape.height_m > ws.max[2] - ws.min[2]:
        raise SceneError(source_path, "target.shape", "is taller than the workspace")

    placement = None
    if model.placement is not None:
        placement = Placement(tuple(model.placement.gap), model.placement.target_hidden, model.placement.jitter)  # type: ignore[arg-type]

    return Scene(
        name=model.name,
        description=model.description,
        robot=robot,
        workspace=workspace,
        objects=tuple(objects),
        target=Target(target_shape, target_pose),
        placement=placement,
        source=source_path,
    )


def scene_to_dict(scene: Scene) -> dict[str, Any]:
    """The scene as `tamp-scene/1` data (the inverse of `scene_from_dict`)."""
    robot_ref: str = scene.robot.name
    if scene.robot.source != (CONFIG_DIR / "robots" / f"{scene.robot.name}.yaml").resolve():
        robot_ref = str(scene.robot.source)
    data: dict[str, Any] = {
        "format": SCENE_FORMAT,
        "name": scene.name,
        "description": scene.description,
        "robot": robot_ref,
        "workspace": {
            "min": list(scene.workspace.min_m),
            "max": list(scene.workspace.max_m),
            "voxel": scene.workspace.voxel_m,
        },
        "objects": [{"id": o.id, "shape": shape_to_dict(o.shape), "pose": o.pose.as_list()} for o in scene.objects],
        "target": {"shape": shape_to_dict(scene.target.shape)},
    }
    if scene.target.pose is not None:
        data["target"]["pose"] = scene.target.pose.as_list()
    if scene.placement is not None:
        data["placement"] = {"gap": list(scene.placement.gap_m), "target_hidden": scene.placement.target_hidden}
        if scene.placement.jitter_m > 0:
            data["placement"]["jitter"] = scene.placement.jitter_m
    return data


def shape_to_dict(shape: Shape) -> dict[str, Any]:
    if isinstance(shape, Cylinder):
        return {"type": "cylinder", "radius": shape.radius_m, "height": shape.height_m}
    if isinstance(shape, Box):
        return {"type": "box", "size": list(shape.size_m)}
    return {"type": "prism", "height": shape.height_m, "footprint": [list(p) for p in shape.footprint_m]}


def _shape_from_model(model: Any, source: Path, field: str) -> Shape:
    if isinstance(model, _CylinderModel):
        return Cylinder(model.radius, model.height)
    if isinstance(model, _BoxModel):
        return Box(tuple(model.size))  # type: ignore[arg-type]
    poly = np.asarray(model.footprint, dtype=float)
    if len(poly) < 3:
        raise SceneError(source, f"{field}.footprint", "needs at least 3 vertices")
    if not is_convex_ccw(poly):
        raise SceneError(source, f"{field}.footprint", "must be convex and counter-clockwise")
    return Prism(model.height, tuple((float(x), float(y)) for x, y in model.footprint))


def fits_inside(workspace: Workspace, shape: Shape, pose: Pose2) -> str | None:
    """None when the object fits in the workspace, else which rule it breaks."""
    poly = footprint_polygon(shape, pose)
    if isinstance(shape, Cylinder):
        lo = np.array([pose.x_m - shape.radius_m, pose.y_m - shape.radius_m])
        hi = np.array([pose.x_m + shape.radius_m, pose.y_m + shape.radius_m])
    else:
        lo, hi = poly.min(axis=0), poly.max(axis=0)
    eps = 1e-9
    if (
        lo[0] < workspace.min_m[0] - eps
        or hi[0] > workspace.max_m[0] + eps
        or lo[1] < workspace.min_m[1] - eps
        or hi[1] > workspace.max_m[1] + eps
    ):
        return "pose"
    if shape.height_m > workspace.max_m[2] - workspace.min_m[2] + eps:
        return "shape"
    return None


def _check_inside(workspace: Workspace, shape: Shape, pose: Pose2, source: Path, field: str) -> None:
    broken = fits_inside(workspace, shape, pose)
    if broken == "pose":
        raise SceneError(source, f"{field}.pose", "the footprint does not fit inside the workspace")
    if broken == "shape":
        raise SceneError(source, f"{field}.shape", "is taller than the workspace")


def _resolve_robot(ref: str, base_dir: Path) -> Path:
    if "/" not in ref and not ref.endswith((".yaml", ".yml")):
        return CONFIG_DIR / "robots" / f"{ref}.yaml"
    p = Path(ref)
    return p if p.is_absolute() else (base_dir / p)


# ---------------------------------------------------------------------------------------------
# Robot pose candidates (thesis 4.1)


@dataclass(frozen=True)
class RobotPoses:
    """The robot pose candidates a plan may use, and which one the robot starts at."""

    poses: tuple[Pose2, ...]
    """Candidates of (4.1)-(4.3), left to right; possibly the start pose appended, then the
    candidates beside the cell (`robot_pose_candidates`'s `side_m`)."""
    start: int
    """Index of the start pose in `poses`."""


def robot_pose_candidates(
    workspace: Workspace, objects: tuple[SceneObject, ...], n_poses: int, d_wr_m: float, side_m: float = 0.0
) -> RobotPoses:
    """Candidates at d_wr in front of the workspace, each facing the mean object position (4.1-4.2).

    The start pose is the global origin facing the objects; where a candidate stands within
    1 cm of it (the middle one for odd N_r), the robot starts at that candidate. With `side_m` > 0
    two candidates follow those, on the same line `side_m` beyond each side board (right, then
    left), facing the objects too (`PlanningSpec.side_pose_offset_m`).
    """
    if objects:
        mean = np.mean([[o.pose.x_m, o.pose.y_m] for o in objects], axis=0)
    else:
        mean = np.array([(workspace.min_m[0] + workspace.max_m[0]) / 2, (workspace.min_m[1] + workspace.max_m[1]) / 2])
    x_r = workspace.min_m[0] - d_wr_m
    y_min, y_max = workspace.min_m[1], workspace.max_m[1]
    poses = []
    for i in range(1, n_poses + 1):
        y_r = i / (n_poses + 1) * y_min + (n_poses + 1 - i) / (n_poses + 1) * y_max
        yaw = math.degrees(math.atan2(mean[1] - y_r, mean[0] - x_r))
        poses.append(canonical_pose(x_r, y_r, yaw))
    start = next((i for i, p in enumerate(poses) if math.hypot(p.x_m, p.y_m) < 0.01), None)
    if start is None:
        poses.append(canonical_pose(0.0, 0.0, math.degrees(math.atan2(mean[1], mean[0]))))
        start = len(poses) - 1
    if side_m > 0:
        for y_r in (y_min - side_m, y_max + side_m):
            poses.append(canonical_pose(x_r, y_r, math.degrees(math.atan2(mean[1] - y_r, mean[0] - x_r))))
    return RobotPoses(tuple(poses), start)
