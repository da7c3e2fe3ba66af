"""Foxglove's well-known messages as JSON (`foxglove.FrameTransform`, `foxglove.PointCloud`,
`foxglove.SceneUpdate`), so Foxglove shows a recorded run without plugins.

Foxglove picks its panels by schema name; the JSON schemas here are written for the fields we
emit (Foxglove's published ones describe the same fields). Frames: `world` (the run's start
pose), `base_link`.
"""

from __future__ import annotations

import base64
import math
from typing import Any

import numpy as np

from tamp.geometry import Box, Cylinder, Pose2, footprint_polygon

WORLD_FRAME = "world"
BASE_FRAME = "base_link"


def _o(title: str | None = None, **props: Any) -> dict:
    out: dict[str, Any] = {"type": "object", "properties": props, "required": list(props)}
    if title:
        out["title"] = title
    return out


def _a(item: dict) -> dict:
    return {"type": "array", "items": item}


_N, _S, _I, _B = {"type": "number"}, {"type": "string"}, {"type": "integer"}, {"type": "boolean"}
_TIME = _o("time", sec=_I, nsec=_I)
_VEC3 = _o("foxglove.Vector3", x=_N, y=_N, z=_N)
_POINT3 = _o("foxglove.Point3", x=_N, y=_N, z=_N)
_QUAT = _o("foxglove.Quaternion", x=_N, y=_N, z=_N, w=_N)
_POSE = _o("foxglove.Pose", position=_VEC3, orientation=_QUAT)
_COLOR = _o("foxglove.Color", r=_N, g=_N, b=_N, a=_N)
_ENTITY = _o(
    "foxglove.SceneEntity",
    timestamp=_TIME,
    frame_id=_S,
    id=_S,
    lifetime=_o("duration", sec=_I, nsec=_I),
    frame_locked=_B,
    metadata=_a(_o("foxglove.KeyValuePair", key=_S, value=_S)),
    arrows=_a({"type": "object"}),
    spheres=_a({"type": "object"}),
    lines=_a({"type": "object"}),
    models=_a({"type": "object"}),
    cubes=_a(_o("foxglove.CubePrimitive", pose=_POSE, size=_VEC3, color=_COLOR)),
    cylinders=_a(_o("foxglove.CylinderPrimitive", pose=_POSE, size=_VEC3, bottom_scale=_N, top_scale=_N, color=_COLOR)),
    triangles=_a(
        _o(
            "foxglove.TriangleListPrimitive",
            pose=_POSE,
            points=_a(_POINT3),
            color=_COLOR,
            colors=_a(_COLOR),
            indices=_a(_I),
        )
    ),
    texts=_a(
        _o("foxglove.TextPrimitive", pose=_POSE, billboard=_B, font_size=_N, scale_invariant=_B, color=_COLOR, text=_S)
    ),
)
SCHEMAS: dict[str, dict] = {
    "foxglove.FrameTransform": _o(
        "foxglove.FrameTransform",
        timestamp=_TIME,
        parent_frame_id=_S,
        child_frame_id=_S,
        translation=_VEC3,
        rotation=_QUAT,
    ),
    "foxglove.PointCloud": _o(
        "foxglove.PointCloud",
        timestamp=_TIME,
        frame_id=_S,
        pose=_POSE,
        point_stride=_I,
        fields=_a(_o("foxglove.PackedElementField", name=_S, offset=_I, type=_I)),
        data={"type": "string", "contentEncoding": "base64"},
    ),
    "foxglove.SceneUpdate": _o(
        "foxglove.SceneUpdate",
        deletions=_a(_o("foxglove.SceneEntityDeletion", timestamp=_TIME, type=_I, id=_S)),
        entities=_a(_ENTITY),
    ),
}
_UINT8, _FLOAT32 = 1, 7


def _time(stamp_ns: int) -> dict:
    return {"sec": int(stamp_ns // 10**9), "nsec": int(stamp_ns % 10**9)}


def _pose(x: float, y: float, z: float, yaw_deg: float = 0.0) -> dict:
    h = math.radians(yaw_deg) / 2
    return {
        "position": {"x": x, "y": y, "z": z},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(h), "w": math.cos(h)},
    }


def _rgba(rgb: tuple[float, float, float], a: float = 1.0) -> dict:
    return {"r": rgb[0], "g": rgb[1], "b": rgb[2], "a": a}


def frame_transform(stamp_ns: int, base: Pose2) -> dict:
    """world -> base_link with the base at `base`."""
    p = _pose(base.x_m, base.y_m, 0.0, base.yaw_deg)
    return {
        "timestamp": _time(stamp_ns),
        "parent_frame_id": WORLD_FRAME,
        "child_frame_id": BASE_FRAME,
        "translation": p["position"],
        "rotation": p["orientation"],
    }


def point_cloud(stamp_ns: int, points_world: np.ndarray, rgb: np.ndarray) -> dict:
    """Points in the world frame with their colours (x y z float32, r g b a uint8)."""
    n = len(points_world)
    buf = np.zeros((n, 16), dtype=np.uint8)
    buf[:, :12] = np.ascontiguousarray(points_world, dtype=np.float32).view(np.uint8).reshape(n, 12)
    buf[:, 12:15] = np.clip(rgb, 0, 255).astype(np.uint8)
    buf[:, 15] = 255
    fields = [{"name": n_, "offset": 4 * i, "type": _FLOAT32} for i, n_ in enumerate("xyz")]
    fields += [{"name": n_, "offset": 12 + i, "type": _UINT8} for i, n_ in enumerate(("red", "green", "blue", "alpha"))]
    return {
        "timestamp": _time(stamp_ns),
        "frame_id": WORLD_FRAME,
        "pose": _pose(0.0, 0.0, 0.0),
        "point_stride": 16,
        "fields": fields,
        "data": base64.b64encode(buf.tobytes()).decode(),
    }


def _entity(stamp_ns: int, id_: str, **prims: list) -> dict:
    e: dict[str, Any] = {
        "timestamp": _time(stamp_ns),
        "frame_id": WORLD_FRAME,
        "id": id_,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": False,
        "metadata": [],
    }
    for k in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        e[k] = prims.get(k, [])
    return e


def _solid(shape, pose: Pose2, z0_m: float, color: dict) -> dict:
    """One primitive for an object footprint extruded from z0: a cylinder, a cube or triangles."""
    h = shape.height_m
    if isinstance(shape, Cylinder):
        return {
            "cylinders": [
                {
                    "pose": _pose(pose.x_m, pose.y_m, z0_m + h / 2),
                    "size": {"x": 2 * shape.radius_m, "y": 2 * shape.radius_m, "z": h},
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": color,
                }
            ]
        }
    if isinstance(shape, Box):
        return {
            "cubes": [
                {
                    "pose": _pose(pose.x_m, pose.y_m, z0_m + h / 2, pose.yaw_deg),
                    "size": {"x": shape.size_m[0], "y": shape.size_m[1], "z": h},
                    "color": color,
                }
            ]
        }
    poly = np.asarray(footprint_polygon(shape, pose))
    n = len(poly)
    pts = [{"x": float(x), "y": float(y), "z": z} for z in (z0_m, z0_m + h) for x, y in poly]
    idx: list[int] = []
    for i in range(1, n - 1):  # bottom and top fans
        idx += [0, i + 1, i, n, n + i, n + i + 1]
    for i in range(n):  # sides
        j = (i + 1) % n
        idx += [i, j, n + j, i, n + j, n + i]
    return {"triangles": [{"pose": _pose(0.0, 0.0, 0.0), "points": pts, "color": color, "colors": [], "indices": idx}]}


def scene_update(stamp_ns: int, scene, boards: list[tuple[np.ndarray, np.ndarray]], target_seen: bool) -> dict:
    """The world model of one view: the cell's boards (min, max corners), the objects, and the
    target where it is seen. Replaces the previous view's entities."""
    z0 = scene.workspace.min_m[2]
    entities = [
        _entity(
            stamp_ns,
            f"board_{i}",
            cubes=[
                {
                    "pose": _pose(*((lo + hi) / 2).tolist()),
                    "size": dict(zip("xyz", (hi - lo).tolist())),
                    "color": _rgba((0.55, 0.45, 0.35), 0.35),
                }
            ],
        )
        for i, (lo, hi) in enumerate(boards)
    ]
    for o in scene.objects:
        entities.append(
            _entity(
                stamp_ns,
                o.id,
                **_solid(o.shape, o.pose, z0, _rgba((0.3, 0.5, 0.9), 0.9)),
                texts=[
                    {
                        "pose": _pose(o.pose.x_m, o.pose.y_m, z0 + o.shape.height_m + 0.03),
                        "billboard": True,
                        "font_size": 14.0,
                        "scale_invariant": True,
                        "color": _rgba((1.0, 1.0, 1.0)),
                        "text": o.id,
                    }
                ],
            )
        )
    if target_seen and scene.target.pose is not None:
        entities.append(
            _entity(
                stamp_ns, "target", **_solid(scene.target.shape, scene.target.pose, z0, _rgba((0.9, 0.15, 0.1), 0.95))
            )
        )
    return {"deletions": [{"timestamp": _time(stamp_ns), "type": 1, "id": ""}], "entities": entities}
