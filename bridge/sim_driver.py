"""A simulated ARIO driver as a zenoh node (spec/zenoh.md): serves the command queryables,
publishes odometry, joint states, head clouds (on capture) and wrist clouds (at the end of every
arm motion), declares its liveliness token.

It refuses commands while no runtime token is alive, answers a repeated command id with the
first reply without moving again, stops all motion on `stop` (any message on that key, even a
malformed one) or when the runtime vanishes, and rejects (and logs) malformed, oversized,
ill-typed or out-of-bounds requests (bridge.schema.CommandBounds) before anything moves; a
fault inside a command is logged and answered, and the driver serves on. Simulated time runs
`speed` times faster than the wall clock; every reported time is simulated.
"""

from __future__ import annotations

import json
import logging
import math
import os
import threading
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np
import zenoh

from bridge.schema import (
    ArmRequest,
    CaptureRequest,
    CommandBounds,
    GotoRequest,
    GripperRequest,
    Keys,
    MessageError,
    StopRequest,
    dumps,
    encode_cloud,
    encode_joint_state,
    encode_odometry,
    parse_request,
    request_id,
)
from bridge.sim_world import SimWorld
from tamp.errors import SceneError

log = logging.getLogger("tamp.sim_driver")
REPLY_CACHE = 1024


class SimDriver:
    """The zenoh face of a `SimWorld`."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        world: SimWorld,
        speed: float = 20.0,
        state_rate_hz: float = 20.0,
        state_path: Path | None = None,
    ) -> None:
        self.session, self.keys, self.world, self.speed = session, keys, world, speed
        self.sim_time_s = 0.0
        self.state_path = state_path
        """Where the world is kept between commands, so a driver killed and started again goes on
        from the last completed command (a real robot stays where it stands)."""
        if state_path is not None and state_path.is_file():
            self.sim_time_s = restore_state(world, state_path)
            log.warning("restored the world of %s at %.1f s", state_path, self.sim_time_s)
        self._lock = threading.Lock()  # one motion at a time; the world is not thread-safe
        self._replies: OrderedDict[str, bytes] = OrderedDict()
        self._stop = threading.Event()
        self._closed = threading.Event()
        self._runtime_alive = False
        kin = world.robot.kinematics
        self.bounds = CommandBounds(
            tuple(world.scene.robot.arm.joints), kin.lower_rad, kin.upper_rad, world.scene.robot.gripper.spread_max_m
        )
        """What a command may ask of this robot (the URDF's joint limits, the gripper's spread)."""
        self.rejected = 0
        self.moves = 0
        self._pub_odom = session.declare_publisher(keys.odom)
        self._pub_joints = session.declare_publisher(keys.joint_states)
        self._pub_head = session.declare_publisher(keys.head_points)
        self._pub_wrist = session.declare_publisher(keys.wrist_points)
        self._queryables = [
            session.declare_queryable(keys.base_goto, lambda q: self._serve(q, "base/goto")),
            session.declare_queryable(keys.arm_execute, lambda q: self._serve(q, "arm/execute")),
            session.declare_queryable(keys.gripper, lambda q: self._serve(q, "gripper/command")),
            session.declare_queryable(keys.head_capture, lambda q: self._serve(q, "head/capture")),
            session.declare_queryable(keys.stop, lambda q: self._serve(q, "stop")),
            session.declare_queryable(keys.sim_truth, self._truth),
        ]
        self._runtime_sub = session.liveliness().declare_subscriber(keys.runtime_token, self._on_runtime, history=True)
        self._token = session.liveliness().declare_token(keys.driver_token)
        self._state_thread = threading.Thread(target=self._publish_state, args=(1.0 / state_rate_hz,), daemon=True)
        self._state_thread.start()

    def close(self) -> None:
        self._closed.set()
        self._stop.set()
        self._token.undeclare()
        for q in self._queryables:
            q.undeclare()
        self._runtime_sub.undeclare()

    # -- presence -------------------------------------------------------------------------------

    def _on_runtime(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        if self._runtime_alive and not alive:
            log.warning("runtime token vanished: stopping all motion")
            self._stop.set()
        self._runtime_alive = alive

    # -- commands -------------------------------------------------------------------------------

    def _serve(self, query: zenoh.Query, kind: str) -> None:
        payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""
        if kind == "stop":
            self._stop.set()  # a stop stops, whatever else its message says
        try:
            odom = self.world.odom  # the frame the runtime's goals are in
            req = parse_request(kind, payload, self.bounds, (odom.x_m, odom.y_m))
        except MessageError as exc:
            self.rejected += 1
            log.warning("rejected %s", exc)
            query.reply(query.key_expr, dumps({"id": request_id(payload), "ok": False, "error": str(exc)}))
            return
        try:
            data = self._answer(req)
        except Exception as exc:  # a fault of the simulator itself: reported, and the driver serves on
            log.exception("%s %s failed", kind, req.id)
            data = dumps({"id": req.id, "ok": False, "error": f"driver fault: {type(exc).__name__}: {exc}"})
        query.reply(query.key_expr, data)

    def _answer(self, req) -> bytes:
        cached = self._replies.get(req.id)
        if cached is not None:
            return cached  # a repeated id: the first reply, no second motion
        if isinstance(req, StopRequest):
            reply = {"id": req.id, "ok": True}
        elif not self._runtime_alive:
            reply = {"id": req.id, "ok": False, "error": "refused: no runtime is alive"}
        else:
            reply = self._execute(req)
        data = dumps(reply)
        self._replies[req.id] = data
        if len(self._replies) > REPLY_CACHE:
            self._replies.popitem(last=False)
        return data

    def _save(self) -> None:
        if self.state_path is None:
            return
        tmp = self.state_path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"world": self.world.state(), "sim_time_s": self.sim_time_s}))
        os.replace(tmp, self.state_path)  # atomic: a kill leaves the old state or the new one

    def _execute(self, req) -> dict:
        with self._lock:
            try:
                return self._execute_locked(req)
            finally:
                self._save()

    def _execute_locked(self, req) -> dict:
        self._stop.clear()
        w = self.world
        if isinstance(req, GotoRequest):
            duration = w.goto([tuple(p) for p in req.path])
            ok = self._wait(duration)
            self.moves += 1
            return {
                "id": req.id,
                "ok": ok,
                "error": None if ok else "stopped",
                "odom": [w.odom.x_m, w.odom.y_m, w.odom.yaw_rad],
            }
        if isinstance(req, ArmRequest):
            duration = w.execute([(p.q, p.t) for p in req.points], req.motion)
            ok = self._wait(duration)
            self.moves += 1
            # The wrist camera's view where the motion ended (spec: wrist/points during grasps).
            cloud, _ = w.wrist_cloud()
            self._pub_wrist.put(
                encode_cloud(int(self.sim_time_s * 1e9), "wrist_camera_optical", cloud.points, cloud.rgb)
            )
            return {"id": req.id, "ok": ok, "error": None if ok else "stopped", "q": w.q.tolist()}
        if isinstance(req, GripperRequest):
            duration = w.gripper(req.width_m)
            ok = self._wait(duration)
            return {"id": req.id, "ok": ok, "error": None, "width_m": w.width_m, "holding": w.held is not None}
        assert isinstance(req, CaptureRequest)
        cloud, _ = w.head_cloud()
        stamp = int(self.sim_time_s * 1e9)
        self._pub_head.put(encode_cloud(stamp, "head_camera_optical", cloud.points, cloud.rgb))
        return {"id": req.id, "ok": True, "stamp_ns": stamp}

    def _wait(self, duration_s: float) -> bool:
        """Let simulated time pass; False when stopped on the way."""
        end = time.monotonic() + duration_s / self.speed
        t0 = self.sim_time_s
        while time.monotonic() < end:
            if self._stop.wait(min(0.02, max(0.0, end - time.monotonic()))):
                return False
            self.sim_time_s = t0 + (duration_s - (end - time.monotonic()) * self.speed)
        self.sim_time_s = t0 + duration_s
        return True

    def _truth(self, query: zenoh.Query) -> None:
        w = self.world
        query.reply(
            query.key_expr,
            dumps(
                {
                    "base": [w.base.x_m, w.base.y_m, w.base.yaw_deg],
                    "held": w.held,
                    "sim_time_s": self.sim_time_s,
                    "moves": self.moves,
                    "objects": {oid: p.as_list() for oid, (_, p) in w.objects.items()},
                    "rejected": self.rejected,
                    "collisions": w.collisions,
                    "toppled": w.toppled,
                    "physics": type(w).__name__,
                    "held_height_m": None if w.held is None else w.height_m(w.held),
                }
            ),
        )

    def _publish_state(self, period_s: float) -> None:
        while not self._closed.wait(period_s):
            stamp = int(self.sim_time_s * 1e9)
            w = self.world
            try:
                self._pub_odom.put(encode_odometry(stamp, w.odom.x_m, w.odom.y_m, w.odom.yaw_rad))
                self._pub_joints.put(
                    encode_joint_state(stamp, list(w.scene.robot.arm.joints) + ["gripper"], w.q.tolist() + [w.width_m])
                )
            except zenoh.ZError:  # the session closed under us
                return


def restore_state(world: SimWorld, path: Path) -> float:
    """Put `world` where a `--state` file left it; its simulated time, s. SceneError naming the
    file when it is not a state this driver wrote (binary, cut short, or another scene's)."""
    try:
        saved = json.loads(path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise SceneError(path, "(file)", f"is not a driver state (JSON written by --state): {exc}") from None
    except OSError as exc:
        raise SceneError(path, "(file)", f"cannot be read: {exc.strerror}") from None
    if not isinstance(saved, dict) or not isinstance(saved.get("world"), dict):
        raise SceneError(path, "world", "is missing: the file is not a driver state")
    unknown = set(saved["world"].get("objects", {})) - set(world.objects)
    if unknown:
        raise SceneError(path, "world.objects", f"names objects the scene does not have: {sorted(unknown)}")
    try:
        sim_time_s = float(saved["sim_time_s"])
        world.restore(saved["world"])
    except (KeyError, TypeError, ValueError) as exc:
        raise SceneError(path, "world", f"is not a driver state ({type(exc).__name__}: {exc})") from None
    if not math.isfinite(sim_time_s) or sim_time_s < 0:
        raise SceneError(path, "sim_time_s", f"must be a finite time >= 0, got {sim_time_s}")
    return sim_time_s


PHYSICS = ("kinematic", "mujoco")
"""The simulated worlds a driver can serve: the fast 2.5D one, or MuJoCo (the judge)."""


def make_world(scene, physics: str, seed: int):
    """The true world of a simulated driver: `SimWorld` (kinematic) or `PhysicsWorld` (MuJoCo)."""
    from motion.robot import RobotModel

    robot = RobotModel(scene.robot.urdf_path, scene.robot.arm.joints)
    if physics == "mujoco":
        from bridge.physics_world import PhysicsWorld

        return PhysicsWorld(scene, robot, np.random.default_rng(seed))
    return SimWorld(scene, robot, np.random.default_rng(seed))


def run_sim_driver(
    scene,
    config: zenoh.Config,
    robot_name: str,
    speed: float,
    seed: int,
    stop: threading.Event,
    state_path: Path | None = None,
    physics: str = "kinematic",
) -> None:
    """Serve until `stop` is set (the CLI sets it on a signal)."""
    world = make_world(scene, physics, seed)
    with zenoh.open(config) as session:
        driver = SimDriver(session, Keys(robot_name), world, speed, state_path=state_path)
        try:
            stop.wait()
        finally:
            driver.close()
