"""An approach corridor's lengths and widths (`CorridorSpan`), its convex polygons, and their
floor cells as bits: the compiled kernel's and its Python reference's one arithmetic."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tamp.geometry import Cylinder, Pose2, Shape, grid_polygon_unions, local_vertices
from tamp.manipulation import (
    BACK_BOARD_SLACK_M,
    FINGERTIP_INSET_M,
    HOLD_DEPTH_M,
    PALM_CONTACT_M,
    ArmGeometry,
    approach_rectangle,
    back_board_shift_m,
    depth_along,
    width_across,
)
from tamp.world import Workspace

try:
    from tamp._geometry_kernels import corridor_cells_at as _compiled_at
except ImportError:  # built without a C compiler: the Python reference below
    _compiled_at = None


@dataclass(frozen=True)
class CorridorSpan:
    """What the gripper sweeps approaching (x_m, y_m) radially from the shoulder at (sx_m, sy_m),
    from where the line crosses x = start_x_m (the shelf front); lengths beyond the point, m."""

    sx_m: float
    sy_m: float
    x_m: float
    y_m: float
    start_x_m: float
    half_m: float
    """Half the open fingers' width, clearance included."""
    far_m: float
    """How far past the point the fingertips reach (0 for a push, which stops at the side)."""
    far_side_m: float
    """The object's far side beyond the point."""
    body_half_m: float
    """Half the object's width plus the clearance where it is drawn back through its own width
    (the fingertips stop inside it); negative when they do not."""
    palm_far_m: float
    """Where the palm's face stops, beyond the point (negative: short of it)."""
    palm_half_m: float
    finger_thickness_m: float
    voxel_m: float

    def rectangle(self, far_m: float, half_m: float) -> list[tuple[float, float]]:
        """From the shelf front to `far_m` past the point, `half_m` to each side; counter-clockwise."""
        return approach_rectangle(self.sx_m, self.sy_m, self.x_m, self.y_m, self.start_x_m, far_m, half_m)

    def band(self, along_m: tuple[float, float], across_m: tuple[float, float]) -> list[tuple[float, float]]:
        """From `along_m[0]` to `along_m[1]` past the point, `across_m[0]` to `across_m[1]` to the
        approach's left; counter-clockwise."""
        dx, dy = self.x_m - self.sx_m, self.y_m - self.sy_m
        dist = math.sqrt(dx * dx + dy * dy)
        ux, uy = dx / dist, dy / dist
        nx, ny = -uy, ux
        x, y = self.x_m, self.y_m
        (a0, a1), (c0, c1) = along_m, across_m
        return [
            (x + ux * a0 + nx * c0, y + uy * a0 + ny * c0),
            (x + ux * a1 + nx * c0, y + uy * a1 + ny * c0),
            (x + ux * a1 + nx * c1, y + uy * a1 + ny * c1),
            (x + ux * a0 + nx * c1, y + uy * a0 + ny * c1),
        ]


def corridor_span(
    arm: ArmGeometry,
    workspace: Workspace,
    clearance_m: float,
    robot: Pose2,
    shape: Shape,
    pose: Pose2,
    to_far_side: bool,
) -> CorridorSpan:
    """The span of a grasp's approach (`to_far_side`) or a push's, which only reaches the side
    (see `CorridorReach.corridor_mask`)."""
    approach = arm.approach_yaw_deg(robot, pose.x_m, pose.y_m)
    rel = pose.yaw_deg - approach
    # The gripper opens just past the object's width: the fingers' thickness plus the clearance.
    half = min(arm.palm_width_m / 2, width_across(shape, rel) / 2 + arm.finger_thickness_m + clearance_m)
    shift = 0.0
    if to_far_side:
        # Where the motion layer's grasp stops: short of a deep object's centre, and short
        # enough near the back board for the fingertips to keep their clearance from it.
        ux = math.cos(math.radians(approach))
        shift = max(
            arm.grasp_shift_m(shape, rel),
            back_board_shift_m(pose.x_m, ux, workspace.max_m[0], clearance_m, arm.fingertip_reach_m),
        )
    far = arm.fingertip_reach_m - shift if to_far_side else 0.0
    far_side = depth_along(shape, rel)[1]
    body = width_across(shape, rel) / 2 + clearance_m if to_far_side and far < far_side else -1.0
    sx, sy = arm.shoulder(robot)
    return CorridorSpan(
        sx,
        sy,
        pose.x_m,
        pose.y_m,
        workspace.min_m[0],
        half,
        far,
        far_side,
        body,
        -(arm.palm_behind_m + shift),
        arm.palm_width_m / 2 + clearance_m,
        arm.finger_thickness_m,
        workspace.voxel_m,
    )


def corridor_polygons(span: CorridorSpan) -> tuple[list[np.ndarray], list[int]]:
    """The corridor's convex polygons, and which of them reach no farther than the object's far
    side: past it, only a possible target pose touching the object could be hit."""
    polys = [span.rectangle(min(span.far_m, span.far_side_m), span.half_m)]
    if span.body_half_m >= 0:
        polys.append(span.rectangle(span.far_side_m, span.body_half_m))
    if span.far_m > span.far_side_m:
        # Past the far side only the two fingers reach on.
        inner = max(0.0, span.half_m - span.finger_thickness_m)
        edge = span.half_m + span.voxel_m / 2
        polys += [span.band((span.far_side_m, span.far_m), across) for across in ((inner, edge), (-edge, -inner))]
    # The palm behind the fingers is wider; it sweeps the approach up to its face.
    palm = span.rectangle(span.palm_far_m, span.palm_half_m)
    near = [0]
    a, b = polys[0], palm
    if (b[1][0] - b[0][0]) * (a[1][0] - a[0][0]) + (b[1][1] - b[0][1]) * (a[1][1] - a[0][1]) > 1e-12:
        near.append(len(polys))
        polys.append(palm)
    return [np.array(p) for p in polys], near


def crosses_board(polys: list[np.ndarray], workspace: Workspace, tolerance_m: float) -> bool:
    """Whether a vertex lies past a side board or the back board by more than `tolerance_m`."""
    flat = [v for p in polys for v in p.tolist()]
    return (
        min(v[1] for v in flat) < workspace.min_m[1] - tolerance_m
        or max(v[1] for v in flat) > workspace.max_m[1] + tolerance_m
        or max(v[0] for v in flat) > workspace.max_m[0] + tolerance_m
    )


def corridor_masks(
    span: CorridorSpan, workspace: Workspace, tolerance_m: float, cells: np.ndarray
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The floor cells (nx, ny) of the whole corridor and of its part up to the object's far
    side; None for one that crosses a board (`crosses_board`)."""
    polys, near = corridor_polygons(span)
    # Both from one evaluation of their edges.
    groups = {True: range(len(polys)), False: near}
    clear = [
        past for past, group in groups.items() if not crosses_board([polys[k] for k in group], workspace, tolerance_m)
    ]
    masks = dict(zip(clear, grid_polygon_unions(polys, [groups[past] for past in clear], cells)))
    return masks.get(True), masks.get(False)


class CorridorKernel:
    """`corridor_masks` of `corridor_span`'s span as ints (bit k: cell k of the flattened grid),
    both computed by the compiled kernel from the pose with their arithmetic: what `CorridorReach`
    asks of every new placement. `available()` is False where the package was built without it."""

    def __init__(self, arm: ArmGeometry, workspace: Workspace, clearance_m: float, tolerance_m: float) -> None:
        self._arm = (
            arm.palm_width_m,
            arm.finger_thickness_m,
            arm.fingertip_reach_m,
            arm.palm_behind_m,
            clearance_m,
            PALM_CONTACT_M,
            FINGERTIP_INSET_M,
            HOLD_DEPTH_M,
            BACK_BOARD_SLACK_M,
        )
        ws = workspace
        self._frame = (ws.min_m[0], ws.voxel_m, ws.min_m[1], ws.max_m[1], ws.max_m[0], tolerance_m)

    @staticmethod
    def available() -> bool:
        return _compiled_at is not None

    def bits(
        self, shoulder_xy: tuple[float, float], shape: Shape, pose: Pose2, to_far_side: bool, cells: np.ndarray
    ) -> tuple[int | None, int | None]:
        disc = isinstance(shape, Cylinder)
        past, near = _compiled_at(
            shoulder_xy[0],
            shoulder_xy[1],
            pose.x_m,
            pose.y_m,
            pose.yaw_deg,
            shape.radius_m if disc else -1.0,
            None if disc else local_vertices(shape),
            to_far_side,
            self._arm,
            self._frame,
            cells,
        )
        return (
            None if past is None else int.from_bytes(past, "little"),
            None if near is None else int.from_bytes(near, "little"),
        )
