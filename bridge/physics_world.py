"""The simulated ARIO in MuJoCo: the independent judge of grasps, pushes and placements.

Nothing here imports the planner's rules. The arm is the URDF's, position-controlled with its
effort limits and gravity compensation; the fingers are two slide joints added to the URDF's
hand, position-controlled with a force limit; the base follows its commanded path through
stiff servos on three planar joints; the shelf's boards are static boxes; every object is a free body of its
shape with a plausible mass and friction. Whether a grasp holds, a push moves a box by what it
should, or a placement knocks a neighbour over is what the contacts say.

The interface is `SimWorld`'s (the driver cannot tell them apart): `goto`, `execute`, `gripper`
return simulated seconds, `objects`, `held`, `collisions`, `toppled` report the truth, and
clouds are rendered from the bodies' poses by the same ray caster.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from bridge.sim_world import ExecutionNoise, head_cloud, wrist_cloud
from motion.collision import board_boxes
from motion.robot import RobotModel
from perception.render import Cloud
from tamp.geometry import Box, Cylinder, Pose2, Shape, canonical_pose
from tamp.world import Scene

TIMESTEP_S = 0.002
DENSITY_KG_M3 = {Cylinder: 660.0, Box: 250.0}
"""A filled 0.5 l PET bottle is 0.5 kg in 0.75 l of cylinder; boxes and prisms are packaging."""
DEFAULT_DENSITY_KG_M3 = 250.0
FRICTION = 0.8
"""Sliding friction of every contact (PET and cardboard against a gripper pad and a board)."""
FINGER_FORCE_N = 20.0
"""The gripper's force limit per finger."""
HOLD_FORCE_N = 1.0
"""Both fingers pressing an object by at least this much hold it."""
CONTACT_FORCE_N = 5.0
"""A contact of the arm (or of what it holds) with anything else above this is a collision."""
TOPPLED_DEG = 30.0
"""An object whose axis leans more than this has fallen over."""
SETTLE_S = 0.3
"""Simulated time after a command for the world to come to rest."""
_FINGERS = ("finger_left_link", "finger_right_link")
_HAND = ("gripper_link", *_FINGERS)


def _urdf_without_fingers(urdf_text: str) -> str:
    """The URDF with its fixed fingers removed: they are added back as actuated slides."""
    root = ET.fromstring(urdf_text)
    for el in list(root):
        child = el.find("child")
        if (el.tag == "link" and el.get("name") in _FINGERS) or (
            el.tag == "joint" and child is not None and child.get("link") in _FINGERS
        ):
            root.remove(el)
    return ET.tostring(root, encoding="unicode")


BASE_KP, BASE_KV = 1e5, 6e3
"""Servo gains of the base's position (N / m, N s / m)."""
BASE_YAW_KP, BASE_YAW_KV = 1e4, 500.0
ARM_KP, ARM_KV = 400.0, 20.0
"""Position gains of the arm joints (N m / rad, N m s / rad)."""
ARM_DAMPING = 2.0
"""Viscous friction of an arm joint, N m s / rad."""
ARM_FEEDFORWARD_S = (ARM_KV + ARM_DAMPING) / ARM_KP
"""A position servo with velocity gain and joint friction lags a reference moving at v by this
times v (at 0.5 rad/s, 16 mm at the hand); the arm's trajectory controller feeds the velocity
forward, as a joint trajectory controller on the robot does, so the arm follows the commanded path."""
FINGER_KP, FINGER_KV = 2000.0, 50.0
"""Position gains of a finger (N / m, N s / m): it presses with FINGER_FORCE_N once 1 cm short of its target."""


def _position_actuator(
    spec: mujoco.MjSpec, joint: str, kp: float, kv: float, force_limit: float, name: str | None = None
) -> None:
    a = spec.add_actuator(name=name or f"act_{joint}", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    a.set_to_position(kp=kp, kv=kv)
    a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    a.forcerange = [-force_limit, force_limit]


class PhysicsWorld:
    """The true world in MuJoCo; every command method returns how long it took (s)."""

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
        self.scene, self.robot, self.rng, self.noise = scene, robot, rng, noise
        self.base = start
        self.odom = start
        self.collisions: list[str] = []
        """One line per arm command in which the arm, or what it holds, pressed something above CONTACT_FORCE_N."""
        self._shapes: dict[str, Shape] = {o.id: o.shape for o in scene.objects}
        self._shapes["target"] = scene.target.shape
        self._floor_z = scene.workspace.min_m[2]
        self.model = self._build({o.id: o.pose for o in scene.objects} | {"target": scene.target.pose})
        self.data = mujoco.MjData(self.model)
        joints = scene.robot.arm.joints
        self._arm_qadr = np.array([self.model.joint(j).qposadr[0] for j in joints])
        base_joints = ("base_x", "base_y", "base_yaw")
        self._base_qadr = np.array([self.model.joint(j).qposadr[0] for j in base_joints])
        self._base_dadr = np.array([self.model.joint(j).dofadr[0] for j in base_joints])
        self._base_act = np.array([self.model.actuator(f"act_{j}").id for j in base_joints])
        self._arm_act = np.array([self.model.actuator(f"act_{j}").id for j in joints])
        self._finger_qadr = np.array([self.model.joint(f"{f}_slide").qposadr[0] for f in _FINGERS])
        self._finger_act = np.array([self.model.actuator(f"act_{f}").id for f in _FINGERS])
        self._object_body = {oid: self.model.body(f"object_{oid}").id for oid in self._shapes}
        self._body_object = {b: oid for oid, b in self._object_body.items()}
        self._hand_bodies = {self.model.body(n).id for n in _HAND}
        self._arm_bodies = {
            self.model.body(n).id for n in ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_link", *_HAND)
        }
        self._spread_max = scene.robot.gripper.spread_max_m
        home = np.radians(np.asarray(scene.robot.arm.home_deg, dtype=float))
        self.data.qpos[self._arm_qadr] = home
        self.data.ctrl[self._arm_act] = home
        self.q_commanded = home
        """Where the trajectory being followed puts the arm now (joint angles, rad)."""
        self.tracking_m = 0.0
        """The gripper's largest distance from its commanded path during the last arm command, m."""
        self._commanded = mujoco.MjData(self.model)
        self._gripper = self.model.body("gripper_link").id
        self.held: str | None = None
        self._set_base(start, teleport=True)
        mujoco.mj_forward(self.model, self.data)
        self._run(SETTLE_S, [])  # objects come to rest on the floor

    # -- the model ---------------------------------------------------------------------------------

    def _build(self, poses: dict[str, Pose2]) -> mujoco.MjModel:
        spec = mujoco.MjSpec.from_string(_urdf_without_fingers(self.robot.urdf_text))
        spec.option.timestep = TIMESTEP_S
        # Elliptic friction cones with a high impedance ratio: a held object does not creep out
        # of the fingers under its own weight, as it does with MuJoCo's default soft pyramids.
        spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
        spec.option.impratio = 10.0
        spec.option.noslip_iterations = 3
        spec.worldbody.add_geom(
            name="room_floor",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[5.0, 5.0, 0.1],
            friction=[FRICTION, 0.01, 0.001],
            contype=2,
            conaffinity=2,
        )
        # The base slides and turns on the room's floor through three joints held by stiff
        # position servos: a moving body with real velocities (a kinematic mocap body would
        # teleport the hand out of its friction grip). The robot does not touch the room floor
        # (contype 1), the objects do (contype 1 | 2).
        base = spec.body("base_link")
        for name, kind, axis in (
            ("base_x", mujoco.mjtJoint.mjJNT_SLIDE, [1, 0, 0]),
            ("base_y", mujoco.mjtJoint.mjJNT_SLIDE, [0, 1, 0]),
            ("base_yaw", mujoco.mjtJoint.mjJNT_HINGE, [0, 0, 1]),
        ):
            base.add_joint(name=name, type=kind, axis=axis)
        _position_actuator(spec, "base_x", BASE_KP, BASE_KV, 1e4)
        _position_actuator(spec, "base_y", BASE_KP, BASE_KV, 1e4)
        _position_actuator(spec, "base_yaw", BASE_YAW_KP, BASE_YAW_KV, 1e4)
        urdf = ET.fromstring(self.robot.urdf_text)
        effort = {
            j.get("name"): float(j.find("limit").get("effort"))
            for j in urdf.iter("joint")
            if j.find("limit") is not None
        }
        for name in ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_link", "gripper_link"):
            spec.body(name).gravcomp = 1.0
        for joint in self.scene.robot.arm.joints:
            spec.joint(joint).damping = [ARM_DAMPING, 0.0, 0.0]
            spec.joint(joint).armature = 0.05
            _position_actuator(spec, joint, ARM_KP, ARM_KV, effort.get(joint, 50.0))
        hand = spec.body("gripper_link")
        g = self.scene.robot.gripper
        for name, side in zip(_FINGERS, (1.0, -1.0)):
            finger = hand.add_body(
                name=name, pos=[0.06, side * (g.spread_max_m / 2 + g.finger_thickness_m / 2), 0.0], gravcomp=1.0
            )
            finger.add_joint(
                name=f"{name}_slide",
                type=mujoco.mjtJoint.mjJNT_SLIDE,
                axis=[0.0, -side, 0.0],
                range=[0.0, g.spread_max_m / 2],
                damping=[5.0, 0.0, 0.0],
                armature=0.01,
            )
            finger.add_geom(
                name=f"{name}_pad",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=[g.finger_length_m / 2, 0.0, 0.0],
                size=[g.finger_length_m / 2, g.finger_thickness_m / 2, 0.02],
                mass=0.05,
                friction=[FRICTION * 1.5, 0.01, 0.001],
            )
            _position_actuator(spec, f"{name}_slide", FINGER_KP, FINGER_KV, FINGER_FORCE_N, name=f"act_{name}")
        for k, (size, centre) in enumerate(board_boxes(self.scene.workspace)):
            spec.worldbody.add_geom(
                name=f"board_{k}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                pos=centre.tolist(),
                size=(np.asarray(size) / 2).tolist(),
                friction=[FRICTION, 0.01, 0.001],
            )
        for oid, pose in poses.items():
            shape = self._shapes[oid]
            body = spec.worldbody.add_body(
                name=f"object_{oid}",
                pos=[pose.x_m, pose.y_m, self._floor_z + shape.height_m / 2 + 1e-4],
                quat=[math.cos(pose.yaw_rad / 2), 0.0, 0.0, math.sin(pose.yaw_rad / 2)],
            )
            body.add_freejoint()
            density = DENSITY_KG_M3.get(type(shape), DEFAULT_DENSITY_KG_M3)
            friction = [FRICTION, 0.01, 0.001]
            kw = {
                "density": density,
                "friction": friction,
                "contype": 3,
                "conaffinity": 3,
            }  # the robot, the boards and the room floor
            if isinstance(shape, Cylinder):
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[shape.radius_m, shape.height_m / 2, 0.0], **kw)
            elif isinstance(shape, Box):
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[v / 2 for v in shape.size_m], **kw)
            else:
                h = shape.height_m / 2
                verts = [[float(x), float(y), z] for x, y in shape.local_polygon() for z in (-h, h)]
                spec.add_mesh(name=f"mesh_{oid}", uservert=np.ravel(verts).tolist())
                body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"mesh_{oid}", **kw)
        return spec.compile()

    # -- the truth -----------------------------------------------------------------------------------

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._arm_qadr].copy()

    @property
    def width_m(self) -> float:
        """The opening between the fingers' inner faces, m."""
        return float(self._spread_max - self.data.qpos[self._finger_qadr].sum())

    @property
    def objects(self) -> dict[str, tuple[Shape, Pose2]]:
        """Every object's footprint pose (its centre and its heading about the vertical)."""
        out = {}
        for oid, b in self._object_body.items():
            x, y = self.data.xpos[b][:2]
            R = self.data.xmat[b].reshape(3, 3)
            out[oid] = (
                self._shapes[oid],
                canonical_pose(float(x), float(y), math.degrees(math.atan2(R[1, 0], R[0, 0]))),
            )
        return out

    @property
    def toppled(self) -> list[str]:
        """The objects lying over: their axis leans more than TOPPLED_DEG."""
        return [
            oid
            for oid, b in self._object_body.items()
            if self.data.xmat[b].reshape(3, 3)[2, 2] < math.cos(math.radians(TOPPLED_DEG))
        ]

    def height_m(self, oid: str) -> float:
        """How far an object's bottom is above the floor, m (a lifted object's is above 0)."""
        return float(self.data.xpos[self._object_body[oid]][2] - self._floor_z - self._shapes[oid].height_m / 2)

    def finger_forces_n(self) -> dict[str, tuple[float, float]]:
        """How hard each finger squeezes each object it touches, N: the normal force along the
        fingers' closing direction (a fingertip pressing a face in front of it squeezes nothing)."""
        y_hand = self.data.xmat[self.model.body("gripper_link").id].reshape(3, 3)[:, 1]
        inward = {self.model.body(f).id: -sign * y_hand for f, sign in zip(_FINGERS, (1.0, -1.0))}
        out: dict[str, list[float]] = {}
        f = np.zeros(6)
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            b1, b2 = self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2]
            for finger, other, sign in ((b1, b2, 1.0), (b2, b1, -1.0)):
                if finger in inward and other in self._body_object:
                    mujoco.mj_contactForce(self.model, self.data, i, f)
                    # The normal force on geom2 from geom1 (the frame's first row is the normal, from
                    # geom1 to geom2), on the object from the finger; friction squeezes nothing.
                    on_object = sign * f[0] * c.frame[:3]
                    squeeze = max(0.0, float(on_object @ inward[finger]))
                    forces = out.setdefault(self._body_object[other], [0.0, 0.0])
                    forces[_FINGERS.index(self.model.body(finger).name)] += squeeze
        return {k: (v[0], v[1]) for k, v in out.items()}

    def _holding(self) -> str | None:
        """The object both fingers squeeze by at least HOLD_FORCE_N."""
        pressed = [oid for oid, (fl, fr) in self.finger_forces_n().items() if fl >= HOLD_FORCE_N and fr >= HOLD_FORCE_N]
        return pressed[0] if pressed else None

    # -- stepping ----------------------------------------------------------------------------------

    def _set_base(self, pose: Pose2, *, teleport: bool = False) -> None:
        """Command the base's servos to `pose` (with `teleport`, put it there at rest too)."""
        target = [pose.x_m, pose.y_m, pose.yaw_rad]
        self.data.ctrl[self._base_act] = target
        if teleport:
            self.data.qpos[self._base_qadr] = target
            self.data.qvel[self._base_dadr] = 0.0

    def _true_base(self) -> Pose2:
        x, y, yaw = self.data.qpos[self._base_qadr]
        return canonical_pose(float(x), float(y), math.degrees(float(yaw)))

    def _run(self, duration_s: float, hits: list[str], each=None) -> None:
        """Step for `duration_s`, calling `each(t)` before every step; note collisions in `hits`."""
        steps = max(1, int(round(duration_s / TIMESTEP_S)))
        for k in range(steps):
            if each is not None:
                each((k + 1) * TIMESTEP_S)
            mujoco.mj_step(self.model, self.data)
            if k % 10 == 0 and not hits:
                hit = self._collision()
                if hit:
                    hits.append(hit)

    def _collision(self) -> str | None:
        """An arm link other than the hand pressing anything, the hand pressing a board, or a held
        object pressing anything but the hand and the floor, above CONTACT_FORCE_N."""
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            b = (self.model.geom_bodyid[c.geom1], self.model.geom_bodyid[c.geom2])
            names = (self.model.geom(c.geom1).name, self.model.geom(c.geom2).name)
            for k in (0, 1):
                me, other, other_name = b[k], b[1 - k], names[1 - k]
                arm = me in self._arm_bodies and other not in self._arm_bodies
                held = (
                    self.held is not None
                    and me == self._object_body[self.held]
                    and other not in self._hand_bodies
                    and other_name not in ("board_0", "room_floor")
                )
                if not (arm or held):
                    continue
                if arm and me in self._hand_bodies and other in self._body_object:
                    continue  # the hand on an object is manipulation
                f = np.zeros(6)
                mujoco.mj_contactForce(self.model, self.data, i, f)
                if abs(f[0]) > CONTACT_FORCE_N:
                    what = self._body_object.get(other, other_name or self.model.body(other).name)
                    who = f"held {self.held}" if held else self.model.body(me).name.rsplit("_", 1)[0]
                    return f"{who} touched {what} with {abs(f[0]):.0f} N"
        return None

    # -- commands ------------------------------------------------------------------------------------

    def goto(self, path: list[tuple[float, float, float]]) -> float:
        """Drive the base through the waypoints (world frame) at its speed limits; the end pose
        errs by the base noise, which odometry does not see."""
        speed, turn_speed = (
            self.scene.robot.base.max_linear_speed_m_s,
            math.radians(self.scene.robot.base.max_angular_speed_deg_s),
        )
        x, y, yaw = path[-1]
        ex, ey, eyaw = (
            self.base.x_m - self.odom.x_m,
            self.base.y_m - self.odom.y_m,
            self.base.yaw_deg - self.odom.yaw_deg,
        )
        n = self.noise
        goal = canonical_pose(
            x + ex + self.rng.normal(0, n.base_sigma_m),
            y + ey + self.rng.normal(0, n.base_sigma_m),
            math.degrees(yaw) + eyaw + self.rng.normal(0, n.base_sigma_deg),
        )
        a = self.base
        d = math.hypot(goal.x_m - a.x_m, goal.y_m - a.y_m)
        turn = math.radians(abs((goal.yaw_deg - a.yaw_deg + 180) % 360 - 180))
        # A smooth start and stop (a cosine profile, whose peak speed is pi / 2 its mean): a base
        # that jumped to full speed would fling what the arm holds.
        duration = max(math.pi / 2 * (d / speed + turn / turn_speed), TIMESTEP_S)
        dyaw = (goal.yaw_deg - a.yaw_deg + 180) % 360 - 180

        yaw0 = float(self.data.qpos[self._base_qadr[2]])  # the servo's own angle: it does not wrap

        def each(t: float) -> None:
            s = (1.0 - math.cos(math.pi * min(1.0, t / duration))) / 2
            self.data.ctrl[self._base_act] = [
                a.x_m + s * (goal.x_m - a.x_m),
                a.y_m + s * (goal.y_m - a.y_m),
                yaw0 + s * math.radians(dyaw),
            ]

        hits: list[str] = []
        self._run(duration, hits, each)
        self._run(SETTLE_S, hits)
        self.base, self.odom = self._true_base(), canonical_pose(x, y, math.degrees(yaw))
        self._note(hits, "base motion")
        self._check_hold()
        return duration

    def execute(self, points: list[tuple[list[float], float]], motion: str = "") -> float:
        """Follow a joint trajectory (q rad, t s) with the position controllers. `motion`: what the
        runtime says the motion is, named in the contacts it reports."""
        q0, t0 = self.q, 0.0
        hits: list[str] = []
        self.tracking_m = 0.0
        for q, t in points:
            q1 = np.asarray(q, dtype=float)
            span = max(t - t0, TIMESTEP_S)
            start = q0

            def each(tk: float, start=start, q1=q1, span=span) -> None:
                if round(tk / TIMESTEP_S) % 10 == 0:
                    self.tracking_m = max(self.tracking_m, self._hand_off_path_m())
                self.q_commanded = start + (q1 - start) * min(1.0, tk / span)
                velocity = (q1 - start) / span if tk < span else 0.0
                self.data.ctrl[self._arm_act] = self.q_commanded + ARM_FEEDFORWARD_S * velocity

            self._run(span, hits, each)
            q0, t0 = q1, t
        self._run(SETTLE_S, hits)
        self._note(hits, f"{motion or 'arm motion'} ending at q = {np.round(q0, 3).tolist()}")
        self._check_hold()
        return t0

    def _hand_off_path_m(self) -> float:
        """How far the gripper is from where the commanded joint angles put it, m."""
        self._commanded.qpos[:] = self.data.qpos
        self._commanded.qpos[self._arm_qadr] = self.q_commanded
        mujoco.mj_kinematics(self.model, self._commanded)
        return float(np.linalg.norm(self.data.xpos[self._gripper] - self._commanded.xpos[self._gripper]))

    def _check_hold(self) -> None:
        if self.held is not None and self._holding() != self.held:
            self.held = None  # it slipped out on the way

    def gripper(self, width_m: float) -> float:
        """Open or close to `width_m`; closing on an object holds it when both fingers press it."""
        target = np.clip((self._spread_max - width_m) / 2, 0.0, self._spread_max / 2)
        self.data.ctrl[self._finger_act] = target
        hits: list[str] = []
        self._run(self.scene.robot.motion.gripper_s, hits)
        self.held = self._holding()
        return self.scene.robot.motion.gripper_s

    def _note(self, hits: list[str], what: str) -> None:
        if hits:
            self.collisions.append(f"{hits[0]} ({what})")

    # -- sensing ---------------------------------------------------------------------------------------

    def wrist_cloud(self) -> tuple[Cloud, np.ndarray]:
        return wrist_cloud(self.scene, self.robot, self.base, self.q, self.objects, self.rng, self.noise.sensor)

    def head_cloud(self) -> tuple[Cloud, np.ndarray]:
        return head_cloud(self.scene, self.base, self.objects, self.held, self.rng, self.noise.sensor)

    # -- state (a driver restarting where the robot stands) ------------------------------------------

    def state(self) -> dict:
        return {
            "physics": True,
            "qpos": self.data.qpos.tolist(),
            "qvel": self.data.qvel.tolist(),
            "ctrl": self.data.ctrl.tolist(),
            "base": [self.base.x_m, self.base.y_m, self.base.yaw_deg],
            "odom": [self.odom.x_m, self.odom.y_m, self.odom.yaw_deg],
            "held": self.held,
            "collisions": self.collisions,
            "rng": self.rng.bit_generator.state,
            "objects": {oid: p.as_list() for oid, (_, p) in self.objects.items()},
        }

    def restore(self, state: dict) -> None:
        self.data.qpos[:] = state["qpos"]
        self.data.qvel[:] = state["qvel"]
        self.data.ctrl[:] = state["ctrl"]
        self.q_commanded = np.asarray(state["ctrl"], dtype=float)[self._arm_act]
        self.base, self.odom = Pose2(*state["base"]), Pose2(*state["odom"])
        mujoco.mj_forward(self.model, self.data)
        self.held, self.collisions = state["held"], list(state["collisions"])
        self.rng.bit_generator.state = state["rng"]
