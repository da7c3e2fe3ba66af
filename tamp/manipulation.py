"""Grasp, place and push-aside models and the object poses they predict (thesis 3.4, 3.5).

The arm is a 5-DOF arm with horizontal grasps: its gripper points radially from the
shoulder-yaw axis, so the approach direction to a point is fixed by the robot pose. In the
gripper frame (x along the approach, y across, the fingers closing along y) the thesis turns a
grasped object by the contact-quadrant rule of 3.5.1 to a local minimum of its width along y;
the fingers here hold it at the yaw they find it, which is what MuJoCo's pads do (`squeeze` is
that turn, and `ArmGeometry.grasp` says why it is not applied). A push with the flat plate of
3.5.2 turns the object about its centre until a face lies against the plate, i.e. to a local
minimum of its extent along the push direction, which in the arm frame is also y.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from tamp.footprint_distance import (
    footprint_distance,
    polygon_disc_distance,
    polygons_closer_than,
)
from tamp.geometry import Box, Cylinder, Pose2, Shape, canonical_pose, footprint_vertices, local_vertices

if TYPE_CHECKING:
    from tamp.robot_file import RobotSpec


# The functions below are pure and asked the same questions again and again by the search (one
# object at a handful of relative yaws): memoised, bounded.
@functools.lru_cache(maxsize=65536)
def width_across(shape: Shape, rel_yaw_deg: float) -> float:
    """Extent along the gripper's y axis of the object turned by rel_yaw relative to the gripper."""
    if isinstance(shape, Cylinder):
        return 2 * shape.radius_m
    c, s = math.cos(math.radians(rel_yaw_deg)), math.sin(math.radians(rel_yaw_deg))
    ys = [x * s + y * c for x, y in local_vertices(shape)]
    return max(ys) - min(ys)


@functools.lru_cache(maxsize=65536)
def depth_along(shape: Shape, rel_yaw_deg: float) -> tuple[float, float]:
    """Extent (min, max) along the gripper's x axis of the turned object, about its centre."""
    if isinstance(shape, Cylinder):
        return -shape.radius_m, shape.radius_m
    c, s = math.cos(math.radians(rel_yaw_deg)), math.sin(math.radians(rel_yaw_deg))
    xs = [x * c + y * -s for x, y in local_vertices(shape)]
    return min(xs), max(xs)


@functools.lru_cache(maxsize=65536)
def squeeze(shape: Shape, rel_yaw_deg: float, step_deg: float = 1.0) -> float:
    """The relative yaw the object settles at: turn towards a smaller width until it stops falling."""
    if isinstance(shape, Cylinder):
        return rel_yaw_deg
    yaw = rel_yaw_deg
    w = width_across(shape, yaw)
    left, right = width_across(shape, yaw + step_deg), width_across(shape, yaw - step_deg)
    if min(left, right) >= w - 1e-12:
        return yaw
    direction = 1.0 if left < right else -1.0
    for _ in range(int(360 / step_deg)):
        nxt = width_across(shape, yaw + direction * step_deg)
        if nxt >= w - 1e-12:
            break
        yaw, w = yaw + direction * step_deg, nxt
    return yaw


def grasp_shift_m(shape: Shape, rel_yaw_deg: float, palm_behind_m: float, fingertip_reach_m: float) -> float:
    """How far short of the object's centre the grasp point stops along the approach.

    A deep object stops the palm (`palm_behind_m` behind the grasp point) at its near face,
    within PALM_CONTACT_M. Any object stops the fingertips (`fingertip_reach_m` past the grasp
    point) FINGERTIP_INSET_M inside its far side, so what stands right behind it is never
    touched (a bottle in front of the target is graspable), as long as the grasp point stays
    HOLD_DEPTH_M inside the near face. The fingers still close across the object's centre.
    """
    near, far = -depth_along(shape, rel_yaw_deg)[0], depth_along(shape, rel_yaw_deg)[1]
    palm = near - palm_behind_m - PALM_CONTACT_M
    shallow = min(fingertip_reach_m + FINGERTIP_INSET_M - far, near - HOLD_DEPTH_M)
    return max(0.0, palm, shallow)


FINGERTIP_INSET_M = 0.01
"""How far inside an object's far side a grasp's fingertips stop, m: a neighbour touching it
stays beyond the collision clearance."""

HOLD_DEPTH_M = 0.015
"""How far inside an object's near face the grasp point (where the fingers close) stays at
least, m: margin for the object's pose error, so the fingers do close on it."""


BACK_BOARD_SLACK_M = 0.005
"""Room kept between the fingertips and the back board beyond the collision clearance, m."""


def back_board_shift_m(
    x_m: float, approach_x: float, back_x_m: float, clearance_m: float, fingertip_reach_m: float
) -> float:
    """How far short of a grasp point at `x_m` the grasp must stop so that fingertips reaching
    `fingertip_reach_m` past it keep the clearance from the back board (0 when they do anyway);
    `approach_x` is the approach direction's x component."""
    limit = back_x_m - clearance_m - fingertip_reach_m - BACK_BOARD_SLACK_M
    if x_m <= limit or approach_x <= 1e-6:
        return 0.0
    return (x_m - limit) / approach_x


def approach_rectangle(
    sx_m: float, sy_m: float, x_m: float, y_m: float, start_x_m: float, far_m: float, half_m: float
) -> list[tuple[float, float]]:
    """The floor rectangle swept approaching (x, y) radially from the shoulder at (sx, sy): from
    where the line crosses x = start_x (the shelf front) to `far_m` beyond the point, `half_m` to
    each side; counter-clockwise vertices."""
    dx, dy = x_m - sx_m, y_m - sy_m
    dist = math.sqrt(dx * dx + dy * dy)
    ux, uy = dx / dist, dy / dist
    nx, ny = -uy, ux
    # Parameter along the approach where it enters the shelf; never behind the shoulder.
    t0 = (start_x_m - sx_m) / ux if ux > 1e-9 else 0.0
    t0 = max(0.0, min(t0, dist))
    ax, ay = sx_m + ux * t0, sy_m + uy * t0
    bx, by = sx_m + ux * (dist + far_m), sy_m + uy * (dist + far_m)
    h = half_m
    return [
        (ax - nx * h, ay - ny * h),
        (bx - nx * h, by - ny * h),
        (bx + nx * h, by + ny * h),
        (ax + nx * h, ay + ny * h),
    ]


def snap_yaw(yaw_deg: float, step_deg: float) -> float:
    return (round(yaw_deg / step_deg) * step_deg) % 360.0


PALM_CONTACT_M = 0.003
"""How far into an object's near side the palm may come at the grasp, m (the motion layer allows
contact with the grasped object up to `motion.collision.STRADDLE_CONTACT_M`)."""

PUSH_GAP_M = 0.01
"""Clearance of the palm's edge from a pushed object at the push's start, m."""


@dataclass(frozen=True)
class ArmGeometry:
    """The numbers of horizontal manipulation, from the robot file."""

    shoulder_x_m: float
    """Shoulder-yaw axis in the base frame, forward."""
    shoulder_y_m: float
    reach_min_m: float
    """Horizontal gripper-centre distance from the shoulder axis, nearest."""
    reach_max_m: float
    spread_min_m: float
    """Gripper: narrowest width it holds."""
    spread_max_m: float
    """Gripper: widest opening."""
    palm_width_m: float
    """Width of the swept approach corridor."""
    finger_length_m: float
    finger_thickness_m: float
    push_angles_deg: tuple[float, ...]
    """Push-aside angles along the arc, each at least the thesis's 10 degrees."""
    plate_width_m: float
    yaw_step_deg: float
    fingertip_reach_m: float = 0.04
    """How far the fingertips reach past the grasp point; the palm's face is behind it by the rest
    of the finger length."""
    palm_depth_m: float = 0.06
    """The palm's length along the approach, behind its face."""
    hand_height_m: float = 0.05
    """The closed hand's height with the palm horizontal (palm and fingers)."""
    push_upright: bool = False
    """Pushes are made with the wrist rolled a quarter turn: the hand is `hand_height_m` wide
    across the push, and the palm's width stands upright."""

    @classmethod
    def from_spec(cls, robot: RobotSpec) -> ArmGeometry:
        """Unpack the robot file into the plain values the constructor takes."""
        push = robot.push
        n = int(math.floor((push.max_angle_deg - push.min_angle_deg) / push.angle_step_deg + 1e-9)) + 1
        return cls(
            shoulder_x_m=robot.arm.shoulder_xyz_m[0],
            shoulder_y_m=robot.arm.shoulder_xyz_m[1],
            reach_min_m=robot.arm.reach_min_m,
            reach_max_m=robot.arm.reach_max_m,
            spread_min_m=robot.gripper.spread_min_m,
            spread_max_m=robot.gripper.spread_max_m,
            palm_width_m=robot.gripper.palm_width_m,
            finger_length_m=robot.gripper.finger_length_m,
            finger_thickness_m=robot.gripper.finger_thickness_m,
            push_angles_deg=tuple(round(push.min_angle_deg + k * push.angle_step_deg, 6) for k in range(n)),
            plate_width_m=push.plate_width_m,
            yaw_step_deg=robot.planning.yaw_step_deg,
            fingertip_reach_m=robot.gripper.fingertip_reach_m,
            palm_depth_m=robot.gripper.palm_depth_m,
            hand_height_m=robot.gripper.hand_height_m,
            push_upright=push.hand_upright,
        )

    @property
    def palm_behind_m(self) -> float:
        """How far the palm's face is behind the grasp point."""
        return self.finger_length_m - self.fingertip_reach_m

    def grasp_shift_m(self, shape: Shape, rel_yaw_deg: float) -> float:
        """`grasp_shift_m` for this gripper."""
        return grasp_shift_m(shape, rel_yaw_deg, self.palm_behind_m, self.fingertip_reach_m)

    @property
    def push_hand_width_m(self) -> float:
        """How wide the closed hand is across a push: its height when pushing upright, else the palm's width."""
        return self.hand_height_m if self.push_upright else self.palm_width_m

    def hand_footprint(
        self, x_m: float, y_m: float, yaw_rad: float, upright: bool = False
    ) -> tuple[tuple[Box, Pose2], ...]:
        """The closed hand on the floor with its centre (the grasp point) at (x, y), pointing at
        `yaw_rad`: the palm behind its face and the closed fingers ahead of it, as boxes; with
        the wrist rolled a quarter turn (`upright`) both are the hand's height wide."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        palm_mid = -(self.palm_behind_m + self.palm_depth_m / 2)
        fingers_mid = (self.fingertip_reach_m - self.palm_behind_m) / 2
        yaw_deg = math.degrees(yaw_rad)
        palm_w, fingers_w = (
            (self.hand_height_m, self.hand_height_m) if upright else (self.palm_width_m, 2 * self.finger_thickness_m)
        )
        return (
            (Box((self.palm_depth_m, palm_w, 0.05)), Pose2(x_m + c * palm_mid, y_m + s * palm_mid, yaw_deg)),
            (
                Box((self.finger_length_m, fingers_w, 0.04)),
                Pose2(x_m + c * fingers_mid, y_m + s * fingers_mid, yaw_deg),
            ),
        )

    def hand_distance_m(
        self, x_m: float, y_m: float, yaw_rad: float, shape: Shape, pose: Pose2, upright: bool = False
    ) -> float:
        """Floor distance from the closed hand (`hand_footprint`) to an object's footprint."""
        return min(footprint_distance(b, p, shape, pose) for b, p in self.hand_footprint(x_m, y_m, yaw_rad, upright))

    @functools.lru_cache(maxsize=4096)  # noqa: B019 - frozen, hashable self and arguments
    def push_contact(
        self, robot: Pose2, shape: Shape, pose: Pose2, direction: int, gap_m: float = PUSH_GAP_M
    ) -> tuple[float, float, float]:
        """Where the closed hand starts a push (3.4.3): on the object's arc about the shoulder,
        behind it in the push direction, its palm and fingers `gap_m` clear of the object's
        footprint. Returns (x, y) of the hand's centre and the sweep, rad, after which the hand
        touches the object. The hand points radially, so it is turned against the object's face
        by the angle between them: its corner, not its centre line, meets the object first."""
        sx, sy = self._shoulder(robot)
        rho = math.hypot(pose.x_m - sx, pose.y_m - sy)
        radial = math.atan2(pose.y_m - sy, pose.x_m - sx)
        # `hand_distance_m(...) < gap`, stopping at the first part of the hand that is closer, with
        # the object's side computed once: the bisection asks it about 30 times
        disc = (pose.x_m, pose.y_m, shape.radius_m) if isinstance(shape, Cylinder) else None
        target = None if disc else list(footprint_vertices(shape, pose))
        hand = [(local_vertices(b), p) for b, p in self.hand_footprint(0.0, 0.0, 0.0, self.push_upright)]

        def closer(delta: float, gap: float) -> bool:
            a = radial - direction * delta
            x, y = sx + rho * math.cos(a), sy + rho * math.sin(a)
            # the arithmetic of hand_footprint and footprint_vertices, to the bit
            c, s = math.cos(a), math.sin(a)
            yaw = math.radians(math.degrees(a))
            c2, s2 = math.cos(yaw), math.sin(yaw)
            for local, at in hand:
                mid = at.x_m
                px, py = x + c * mid, y + s * mid
                poly = [(u * c2 + v * -s2 + px, u * s2 + v * c2 + py) for u, v in local]
                if disc is None:
                    if polygons_closer_than(poly, target, gap):
                        return True
                elif polygon_disc_distance(tuple(poly), (disc[0], disc[1]), disc[2]) < gap:
                    return True
            return False

        def first(at_least_m: float) -> float:
            # The smallest turn away from the object that leaves the hand this far from it
            # (the distance grows with the turn): bracket, then bisect to a hundredth of a mm.
            lo, hi = 0.0, (shape.bounding_radius_m + self.push_hand_width_m / 2 + at_least_m) / rho
            while closer(hi, at_least_m) and hi < math.pi / 2:
                lo, hi = hi, 2 * hi
            for _ in range(60):
                if (hi - lo) * rho < 1e-5:
                    break
                mid = (lo + hi) / 2
                lo, hi = (mid, hi) if closer(mid, at_least_m) else (lo, mid)
            return hi

        start = first(gap_m)
        touch = first(1e-4)
        a = radial - direction * start
        return sx + rho * math.cos(a), sy + rho * math.sin(a), start - touch

    def push_contact_xy(
        self, robot: Pose2, shape: Shape, pose: Pose2, direction: int, gap_m: float = PUSH_GAP_M
    ) -> np.ndarray:
        """Where the closed hand's centre starts a push (see `push_contact`)."""
        x, y, _ = self.push_contact(robot, shape, pose, direction, gap_m)
        return np.array([x, y])

    def shoulder_xy(self, robot: Pose2) -> np.ndarray:
        c, s = math.cos(robot.yaw_rad), math.sin(robot.yaw_rad)
        return np.array(
            [
                robot.x_m + c * self.shoulder_x_m - s * self.shoulder_y_m,
                robot.y_m + s * self.shoulder_x_m + c * self.shoulder_y_m,
            ]
        )

    @functools.lru_cache(maxsize=64)  # noqa: B019 - frozen, hashable self; a handful of robot poses
    def _shoulder(self, robot: Pose2) -> tuple[float, float]:
        c, s = math.cos(robot.yaw_rad), math.sin(robot.yaw_rad)
        return (
            robot.x_m + c * self.shoulder_x_m - s * self.shoulder_y_m,
            robot.y_m + s * self.shoulder_x_m + c * self.shoulder_y_m,
        )

    def shoulder(self, robot: Pose2) -> tuple[float, float]:
        """The shoulder's (x, y) on the floor, m (`shoulder_xy` as floats)."""
        return self._shoulder(robot)

    def approach_yaw_deg(self, robot: Pose2, x_m: float, y_m: float) -> float:
        sx, sy = self._shoulder(robot)
        return math.degrees(math.atan2(y_m - sy, x_m - sx))

    def reach_m(self, robot: Pose2, x_m: float, y_m: float) -> float:
        sx, sy = self._shoulder(robot)
        return math.hypot(x_m - sx, y_m - sy)

    def in_reach(self, robot: Pose2, x_m: float, y_m: float) -> bool:
        return self.reach_min_m <= self.reach_m(robot, x_m, y_m) <= self.reach_max_m

    def is_large(self, shape: Shape) -> bool:
        """Large when the gripper cannot surround its minimum bounding circle (3.2)."""
        return 2 * shape.bounding_radius_m > self.spread_max_m

    def holds_before_back(self, robot: Pose2, shape: Shape, pose: Pose2, back_x_m: float, clearance_m: float) -> bool:
        """Whether the fingers, stopped short for the back board (`back_board_shift_m`), still close
        on the object: the grasp point stays HOLD_DEPTH_M inside its near face. A small object
        standing against the back board is out of a horizontal grasp's reach (the kinematic and
        the MuJoCo simulators close such a grasp in front of it, on nothing)."""
        approach = self.approach_yaw_deg(robot, pose.x_m, pose.y_m)
        ux = math.cos(math.radians(approach))
        shift = back_board_shift_m(pose.x_m, ux, back_x_m, clearance_m, self.fingertip_reach_m)
        return shift <= -depth_along(shape, pose.yaw_deg - approach)[0] - HOLD_DEPTH_M + 1e-9 or shift <= 1e-9

    def grasp(self, robot: Pose2, shape: Shape, pose: Pose2) -> float | None:
        """The object's yaw relative to the gripper once grasped, or None if no grasp fits (3.4.1).

        The fingers close on the object as it stands: its width across them must fit the opening.
        The thesis lets the closing fingers turn a box to its narrow side first (3.5.1); in MuJoCo
        the pads hold a box at the yaw they find it, and fingers opened only to the turned width
        push it 3-6 cm deeper before they close (benchmarks/grasp_in_physics.py)."""
        approach = self.approach_yaw_deg(robot, pose.x_m, pose.y_m)
        rel = pose.yaw_deg - approach
        w = width_across(shape, rel)
        if not (self.spread_min_m <= w <= self.spread_max_m):
            return None
        return rel

    def place_pose(self, robot: Pose2, rel_yaw_deg: float, x_m: float, y_m: float) -> Pose2:
        """Where a held object ends up when placed with its centre at (x, y) (3.4.2)."""
        yaw = snap_yaw(self.approach_yaw_deg(robot, x_m, y_m) + rel_yaw_deg, self.yaw_step_deg)
        return canonical_pose(x_m, y_m, yaw)

    @functools.lru_cache(maxsize=65536)  # noqa: B019 - frozen, hashable self and arguments
    def push_path(
        self, robot: Pose2, shape: Shape, pose: Pose2, direction: int, angle_deg: float, step_deg: float = 5.0
    ) -> tuple[Pose2, ...]:
        """Poses along a push-aside arc about the shoulder (3.4.3, 3.5.2); direction +1 ccw, -1 cw.

        The thesis models the object's motion as a pure translation along the arm's circular
        trajectory plus a pure rotation about its centre: the turn that settles a face against
        the plate. So the centre follows the arc while the yaw changes only by that settling turn,
        which the plate makes as it pushes: it grows evenly along the arc to the settled yaw at the
        end. (All at once, the turn would swing a back corner into what stands behind the object.)
        """
        sx, sy = self._shoulder(robot)
        rho = math.hypot(pose.x_m - sx, pose.y_m - sy)
        alpha = math.atan2(pose.y_m - sy, pose.x_m - sx)
        rel = pose.yaw_deg - math.degrees(alpha)
        yaw = snap_yaw(pose.yaw_deg + squeeze(shape, rel) - rel, self.yaw_step_deg)
        turn = (yaw - pose.yaw_deg + 180.0) % 360.0 - 180.0
        n = max(1, int(math.ceil(angle_deg / step_deg)))
        path = []
        for k in range(1, n + 1):
            phi = math.radians(direction * angle_deg * k / n)
            yaw_k = yaw if k == n else pose.yaw_deg + turn * k / n
            path.append(canonical_pose(sx + rho * math.cos(alpha + phi), sy + rho * math.sin(alpha + phi), yaw_k))
        return tuple(path)

    def corridor(
        self, robot: Pose2, x_m: float, y_m: float, far_m: float, half_width_m: float, start_x_m: float
    ) -> np.ndarray:
        """The floor rectangle the gripper and its load sweep approaching (x, y) radially.

        From where the approach line crosses x = start_x (the shelf front) to `far_m` beyond
        the point, `half_width_m` to each side; counter-clockwise vertices.
        """
        return np.array(approach_rectangle(*self._shoulder(robot), x_m, y_m, start_x_m, far_m, half_width_m))
