"""The simulated ARIO's true world and physics, without middleware: base, arm, gripper,
objects (the target included), execution noise and rendered head clouds.

Physics is kinematic and 2.5D like the planner's model: a closed gripper whose centre enters
an object's footprint carries it along (a push); closing the gripper inside a footprint
holds that object, which then follows the gripper; opening it sets the object down on the
floor with placement noise.

Every arm motion is checked with coal against the true world as it executes: an arm link
touching a board, a link other than the hand touching an object, or a held object touching
anything is a collision, counted in `collisions` (the hand touching an object is manipulation:
a push or a grasp).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motion.collision import CollisionWorld, object_transform
from motion.robot import RobotModel
from perception.render import T_BODY_OPTICAL, Cloud, SensorNoise, T_world_optical, camera_for, render_items
from tamp.geometry import Pose2, Shape, canonical_pose, footprint_contains
from tamp.manipulation import ArmGeometry
from tamp.visibility import T_world_base, transform_from_xyz_rpy
from tamp.world import Scene

TOUCH_M = 0.001
"""The closed hand carries an object this close to it, m."""
HELD_LIFT_M = 0.003
"""A held object is checked this far above where it is, m: resting on the floor is no collision."""


@dataclass(frozen=True)
class ExecutionNoise:
    """How the simulated robot misses its commands."""

    base_sigma_m: float = 0.004
    """Position error at the end of a base motion (odometry does not see it), m."""
    base_sigma_deg: float = 0.4
    """Heading error at the end of a base motion, deg."""
    place_sigma_m: float = 0.003
    """Where a released object lands against where the gripper was, m."""
    sensor: SensorNoise | None = SensorNoise()


NO_NOISE = ExecutionNoise(0.0, 0.0, 0.0, None)


class SimWorld:
    """State of the simulated robot and shelf; every method returns how long it took (s)."""

    def __init__(
        self,
        scene: Scene,
        robot: RobotModel,
        rng: np.random.Generator,
        noise: ExecutionNoise = ExecutionNoise(),
        start: Pose2 = Pose2(0.0, 0.0, 0.0),
    ) -> None:
        if scene.target.pose is None:
            raise ValueError(f"{scene.source}: the simulator needs the target's true pose")
        self.scene = scene
        self.robot = robot
        self._hand = ArmGeometry.from_spec(scene.robot)
        self.rng = rng
        self.noise = noise
        self.base = start
        """The true base pose."""
        self.odom = start
        """Where wheel odometry believes the base is."""
        self.q = np.radians(np.asarray(scene.robot.arm.home_deg, dtype=float))
        self.width_m = scene.robot.gripper.spread_max_m
        self.held: str | None = None
        self._T_gripper_held = np.eye(4)
        self.objects: dict[str, tuple[Shape, Pose2]] = {o.id: (o.shape, o.pose) for o in scene.objects}
        self.objects["target"] = (scene.target.shape, scene.target.pose)
        self.collisions: list[str] = []
        """One line per arm command that collided in the true world: what touched what."""
        self.base_speed = scene.robot.base.max_linear_speed_m_s
        self.turn_speed = math.radians(scene.robot.base.max_angular_speed_deg_s)

    @property
    def toppled(self) -> list[str]:
        """Objects lying over: none, in a world without physics."""
        return []

    def height_m(self, oid: str) -> float:
        """How far an object's bottom is above the floor, m: a held object is lifted by HELD_LIFT_M."""
        return HELD_LIFT_M if oid == self.held else 0.0

    # -- state (a driver restarting where the robot stands) ----------------------------------------

    def state(self) -> dict:
        """Everything that changes, as JSON data: a restarted driver continues from it."""
        return {
            "base": [self.base.x_m, self.base.y_m, self.base.yaw_deg],
            "odom": [self.odom.x_m, self.odom.y_m, self.odom.yaw_deg],
            "q": self.q.tolist(),
            "width_m": self.width_m,
            "held": self.held,
            "T_gripper_held": self._T_gripper_held.tolist(),
            "objects": {oid: [p.x_m, p.y_m, p.yaw_deg] for oid, (_, p) in self.objects.items()},
            "collisions": self.collisions,
            "rng": self.rng.bit_generator.state,
        }

    def restore(self, state: dict) -> None:
        self.base, self.odom = Pose2(*state["base"]), Pose2(*state["odom"])
        self.q = np.asarray(state["q"], dtype=float)
        self.width_m, self.held = float(state["width_m"]), state["held"]
        self._T_gripper_held = np.asarray(state["T_gripper_held"], dtype=float)
        self.objects = {oid: (self.objects[oid][0], Pose2(*p)) for oid, p in state["objects"].items()}
        self.collisions = list(state["collisions"])
        self.rng.bit_generator.state = state["rng"]

    # -- commands ---------------------------------------------------------------------------------

    def goto(self, path: list[tuple[float, float, float]]) -> float:
        """Drive through the waypoints (world frame); the end pose errs by the base noise."""
        duration = 0.0
        cur = (self.odom.x_m, self.odom.y_m, self.odom.yaw_rad)
        for wp in path:
            d = math.hypot(wp[0] - cur[0], wp[1] - cur[1])
            turn = abs((wp[2] - cur[2] + math.pi) % (2 * math.pi) - math.pi)
            duration += d / self.base_speed + turn / self.turn_speed
            cur = wp
        x, y, yaw = path[-1]
        # The true pose keeps what odometry had already missed and adds this motion's error.
        ex, ey, eyaw = (
            self.base.x_m - self.odom.x_m,
            self.base.y_m - self.odom.y_m,
            self.base.yaw_deg - self.odom.yaw_deg,
        )
        n = self.noise
        self.odom = canonical_pose(x, y, math.degrees(yaw))
        self.base = canonical_pose(
            x + ex + self.rng.normal(0, n.base_sigma_m),
            y + ey + self.rng.normal(0, n.base_sigma_m),
            math.degrees(yaw) + eyaw + self.rng.normal(0, n.base_sigma_deg),
        )
        return duration

    def execute(self, points: list[tuple[list[float], float]], motion: str = "") -> float:
        """Follow a joint trajectory (q rad, t s); objects respond along the way. `motion`: what
        the runtime says the motion is, named in the collision it reports."""
        T_wb = T_world_base(self.base)
        world, ids = self._truth_world(T_wb)
        hit = None
        prev_q, prev_t = self.q, 0.0
        for q, t in points:
            q = np.asarray(q, dtype=float)
            steps = max(1, int(np.ceil(np.abs(q - prev_q).max() / math.radians(0.5))))
            for k in range(1, steps + 1):
                qk = prev_q + (q - prev_q) * k / steps
                if hit is None:
                    hit = next((c for c in world.contacts(qk) if _unintended(*c)), None)
                    if hit is not None:
                        what = ids[int(hit[1].split("_")[1])] if hit[1].startswith("object_") else hit[1]
                        self.collisions.append(
                            f"{hit[0].rsplit('_', 1)[0]} touched {what} at q = {np.round(qk, 3).tolist()}"
                            + (f" ({motion})" if motion else "")
                        )
                carried = self._move_gripper(T_wb, self.q, qk)
                self.q = qk
                if hit is None and carried:
                    # A push carried an object: the arm is checked against where it now stands.
                    world, ids = self._truth_world(T_wb)
            prev_q, prev_t = q, t
        return prev_t

    def _truth_world(self, T_wb: np.ndarray) -> tuple[CollisionWorld, list[str]]:
        """The arm among the true boards and objects, holding what it holds, fingers as open as
        they are (no clearance)."""
        ids = [oid for oid in self.objects if oid != self.held]
        held = None if self.held is None else (self.objects[self.held][0], self._T_gripper_held)
        world = CollisionWorld(
            self.robot,
            T_wb,
            self.scene.workspace,
            [self.objects[i] for i in ids],
            clearance_m=0.0,
            held=held,
            finger_gap_m=self.width_m,
        )  # the fingers as open as they are
        return world, ids

    def gripper(self, width_m: float) -> tuple[float, bool]:
        """Open or close; closing inside an object's footprint holds it."""
        spread = self.scene.robot.gripper
        closing = width_m < self.width_m
        if closing and self.held is None:
            g = self._gripper_world()
            for oid, (shape, pose) in self.objects.items():
                if _inside(shape, pose, g[:2], 0.0) and g[2] < self.scene.workspace.min_m[2] + shape.height_m:
                    self.held = oid
                    # The pads hold it as it stands (MuJoCo's fingers do not turn a box either).
                    T_wg = T_world_base(self.base) @ self.robot.forward(self.q)
                    # Where it sits in the hand, from the floor it stood on (lifted by HELD_LIFT_M:
                    # resting on the floor when set down again is no collision).
                    self._T_gripper_held = np.linalg.inv(T_wg) @ object_transform(
                        shape, pose, self.scene.workspace.min_m[2] + HELD_LIFT_M
                    )
                    break
            self.width_m = max(width_m, spread.spread_min_m) if self.held else width_m
        elif not closing:
            if self.held is not None:
                shape, pose = self.objects[self.held]
                n = self.noise.place_sigma_m
                self.objects[self.held] = (
                    shape,
                    canonical_pose(pose.x_m + self.rng.normal(0, n), pose.y_m + self.rng.normal(0, n), pose.yaw_deg),
                )
                self.held = None
            self.width_m = width_m
        return self.scene.robot.motion.gripper_s

    def wrist_cloud(self) -> tuple[Cloud, np.ndarray]:
        """A wrist camera frame of the true world at the arm's configuration, and the camera's optical pose."""
        return wrist_cloud(self.scene, self.robot, self.base, self.q, self.objects, self.rng, self.noise.sensor)

    def head_cloud(self) -> tuple[Cloud, np.ndarray]:
        """A head frame of the true world and the camera's true optical pose."""
        return head_cloud(self.scene, self.base, self.objects, self.held, self.rng, self.noise.sensor)

    # -- physics ----------------------------------------------------------------------------------

    def _gripper_world(self, q: np.ndarray | None = None) -> np.ndarray:
        T = T_world_base(self.base) @ self.robot.forward(self.q if q is None else q)
        return T[:3, 3]

    def _move_gripper(self, T_wb: np.ndarray, q_from: np.ndarray, q_to: np.ndarray) -> bool:
        """Move what the hand holds or carries from `q_from` to `q_to`; True when the closed hand
        carried an object it does not hold (a push)."""
        Ta, Tb = T_wb @ self.robot.forward(q_from), T_wb @ self.robot.forward(q_to)
        a, b = Ta[:3, 3], Tb[:3, 3]
        turn = math.atan2(Tb[1, 0], Tb[0, 0]) - math.atan2(Ta[1, 0], Ta[0, 0])
        c, s = math.cos(turn), math.sin(turn)
        if self.held is not None:
            # Rigid in the hand: it turns with the gripper as the shoulder swings.
            shape, _ = self.objects[self.held]
            T = Tb @ self._T_gripper_held
            self.objects[self.held] = (
                shape,
                canonical_pose(T[0, 3], T[1, 3], math.degrees(math.atan2(T[1, 0], T[0, 0]))),
            )
            return False
        if self.width_m > self.scene.robot.gripper.spread_min_m + 1e-6:
            return False  # an open gripper's fingers straddle what they approach
        floor = self.scene.workspace.min_m[2]
        yaw_b = math.atan2(Tb[1, 0], Tb[0, 0])
        upright = abs(Tb[2, 1]) > math.sqrt(0.5)  # the fingers close up and down: the wrist rolled a quarter turn
        carried = False
        for oid, (shape, pose) in self.objects.items():
            # The closed hand (palm and fingers) carries what it touches along (moving away from
            # an object does not pull it).
            towards = (b[0] - a[0]) * (pose.x_m - a[0]) + (b[1] - a[1]) * (pose.y_m - a[1]) > 0
            if (
                towards
                and b[2] < floor + shape.height_m
                and self._hand.hand_distance_m(b[0], b[1], yaw_b, shape, pose, upright) < TOUCH_M
            ):
                # Carried rigidly with the plate's planar motion (so a shoulder sweep moves it
                # along its arc); its yaw stays, as the thesis's push model has it.
                rx, ry = pose.x_m - a[0], pose.y_m - a[1]
                self.objects[oid] = (
                    shape,
                    canonical_pose(b[0] + c * rx - s * ry, b[1] + s * rx + c * ry, pose.yaw_deg),
                )
                carried = True
        return carried


def wrist_cloud(
    scene: Scene,
    robot: RobotModel,
    base: Pose2,
    q: np.ndarray,
    objects: dict[str, tuple[Shape, Pose2]],
    rng: np.random.Generator,
    noise: SensorNoise | None,
) -> tuple[Cloud, np.ndarray]:
    """A wrist camera frame of `objects` (the target among them) with the arm at `q`, and the camera's optical pose."""
    cam = scene.robot.wrist_camera
    items = render_items([(oid, s, p) for oid, (s, p) in objects.items() if oid != "target"], objects["target"])
    T = (
        T_world_base(base)
        @ robot.frame_pose(q, cam.parent_link)
        @ transform_from_xyz_rpy(cam.xyz_m, cam.rpy_deg)
        @ T_BODY_OPTICAL
    )
    return camera_for(cam, scene.workspace, items).render(T, rng, noise), T


def head_cloud(
    scene: Scene,
    base: Pose2,
    objects: dict[str, tuple[Shape, Pose2]],
    held: str | None,
    rng: np.random.Generator,
    noise: SensorNoise | None,
) -> tuple[Cloud, np.ndarray]:
    """A head frame of `objects` (what is held is above the cell, out of view) and the camera's optical pose."""
    cam = scene.robot.head_camera
    items = render_items(
        [(oid, s, p) for oid, (s, p) in objects.items() if oid != "target" and oid != held],
        None if held == "target" else objects["target"],
    )
    T = T_world_optical(cam, base)
    return camera_for(cam, scene.workspace, items).render(T, rng, noise), T


def _unintended(moving: str, obstacle: str) -> bool:
    """A contact that is not manipulation: the hand (palm, fingers) on an object is."""
    hand = moving.startswith(("gripper_link", "finger_left_link", "finger_right_link"))
    return not (hand and obstacle.startswith("object_"))


def _inside(shape: Shape, pose: Pose2, xy: np.ndarray, margin_m: float) -> bool:
    return bool(footprint_contains(shape, pose, np.asarray(xy, dtype=float).reshape(1, 2), margin_m)[0])
