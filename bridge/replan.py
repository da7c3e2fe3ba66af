"""Offline planning from a log (`tamp replan`): rebuild the world model from the recorded clouds
and base poses up to a time, and plan from it.

On our own recordings (`/tamp/config` present) the views, poses and planning inputs the runtime
used are replayed through the same `WorldTracker` and `plan_view`, so the plan comes out byte
for byte as the runtime made it, and is compared with the recorded one. A ROS 2 bag
(`sensor_msgs/PointCloud2`, `nav_msgs/Odometry`, `/tf`) needs a scene template for the robot,
the shelf prior and the target's shape; every cloud up to the time is a view, placed by /tf
(world -> base -> cloud frame) or by odometry and the robot's head camera mount, in the frame of
the base at the first cloud.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from bridge.failure_memory import bans_from_json
from bridge.planning_call import RuntimeOptions, plan_view
from bridge.recording import (
    LogMessage,
    RunLog,
    TfTree,
    Topics,
    cloud_arrays,
    matrix,
    planar,
    read_log,
    stamp_ns,
    view_clouds,
)
from perception.render import T_world_optical
from perception.target_fit import with_target_at
from perception.tracker import WorldTracker
from tamp.errors import LogError, SceneError
from tamp.geometry import Pose2
from tamp.plan import Plan
from tamp.problem import SearchProblem
from tamp.robot_file import MotionSpec, PlanningSpec
from tamp.visibility import T_world_base
from tamp.world import CONFIG_DIR, RobotPoses, Scene, Target, scene_from_dict, scene_to_dict


@dataclass(frozen=True, eq=False)
class Replanned:
    """A plan from a log and what it was made from."""

    problem: SearchProblem
    plan: Plan
    at_s: float
    """Log time of the last view used, s."""
    views: int
    recorded: str | None
    """The plan JSON the runtime made from the same views (own recordings only)."""
    notes: tuple[str, ...]

    @property
    def matches(self) -> bool | None:
        """Whether the plan is byte for byte the recorded one (None: nothing to compare)."""
        return None if self.recorded is None else self.plan.to_json(timing=False) == self.recorded


def replan(
    path: str | Path,
    at_s: float | None = None,
    template: Scene | None = None,
    overrides: dict | None = None,
    topics: Topics = Topics(),
    on_expand: Callable | None = None,
    plan_index: int | None = None,
) -> Replanned:
    """Plan from the state a log shows at `at_s` (log time, s; default: our recordings' first
    plan, a bag's last cloud), or, on our recordings, as the runtime's planning call number
    `plan_index` (0-based). `overrides` replace recorded RuntimeOptions fields."""
    log = read_log(path)
    notes = (f"{log.path}: {log.truncated}",) if log.truncated else ()
    try:
        if log.topic("/tamp/config"):
            return _replan_run(log, at_s, plan_index, template, overrides or {}, on_expand, notes)
        return _replan_bag(log, at_s, template, overrides or {}, topics, on_expand, notes)
    except (KeyError, IndexError, TypeError) as exc:
        # A recording whose messages decode but lack what tamp-run/1 puts in them (written by
        # something else, or edited): one line, not a traceback from deep inside.
        raise LogError(
            log.path, f"a recorded message lacks a field of tamp-run/1 ({type(exc).__name__}: {exc})"
        ) from None


def _cloud(log: RunLog, msg: LogMessage):
    decoded = log.decode(msg)
    try:
        points, rgb = cloud_arrays(decoded)
    except ValueError as exc:
        raise LogError(log.path, f"{msg.topic} at {msg.log_time_ns / 1e9:.3f} s: {exc}") from None
    return decoded, points, rgb


def _recorded_template(log: RunLog, config: dict) -> tuple[Scene, tuple[str, ...]]:
    """The run's scene template with the robot file as it was recorded: read from its path when
    that still holds the recorded text, else (recorded on another machine, or the file changed
    since) from the recorded text, its URDF from beside the shipped robot file of that name; its
    planning and motion settings as the run used them, where they were recorded."""
    scene, notes = _recorded_robot_file(log, config)
    settings = config.get("robot_settings")
    if not settings:
        return scene, notes
    robot = scene.robot
    specs = {}
    for section, model in (("planning", PlanningSpec), ("motion", MotionSpec)):
        try:
            specs[section] = model.model_validate(settings[section])
        except KeyError:
            raise LogError(log.path, f"/tamp/config: robot_settings has no {section}") from None
        except ValidationError as exc:
            e = exc.errors()[0]
            where = ".".join(str(k) for k in e["loc"])
            raise LogError(log.path, f"/tamp/config: robot_settings.{section}.{where}: {e['msg']}") from None
    planning, motion = specs["planning"], specs["motion"]
    changed = [
        f"{section}.{name}"
        for section, ours, theirs in (("planning", robot.planning, planning), ("motion", robot.motion, motion))
        for name in type(ours).model_fields
        if getattr(ours, name) != getattr(theirs, name)
    ]
    if not changed:
        return scene, notes
    robot = dataclasses.replace(robot, planning=planning, motion=motion)
    return dataclasses.replace(scene, robot=robot), notes + (
        f"the run planned with {', '.join(changed)} other than its robot file's: using the run's",
    )


def _recorded_robot_file(log: RunLog, config: dict) -> tuple[Scene, tuple[str, ...]]:
    source = f"{log.path}:/tamp/config"
    recorded = config.get("robot_file") or {}
    path = Path(recorded.get("path") or config["scene"]["robot"])
    text = recorded.get("text")
    if text is None or (path.is_file() and path.read_text() == text):
        return scene_from_dict(config["scene"], source, base_dir=Path.cwd()), ()
    robot = yaml.safe_load(text)
    urdf = path.parent / robot["urdf"]
    if not urdf.is_file():
        urdf = CONFIG_DIR / "robots" / Path(robot["urdf"]).name
    if not urdf.is_file():
        raise LogError(
            log.path,
            f"the run's robot file {path} is not as recorded and its URDF {robot['urdf']} is nowhere here; "
            "give the scene with --scene",
        )
    robot["urdf"] = str(urdf.resolve())
    with tempfile.TemporaryDirectory() as tmp:
        robot_path = Path(tmp) / path.name
        robot_path.write_text(yaml.safe_dump(robot))
        scene = scene_from_dict(dict(config["scene"], robot=str(robot_path)), source, base_dir=Path.cwd())
    return scene, (f"{path} differs from the run's: using the robot file as recorded (URDF {urdf})",)


def _replan_run(log: RunLog, at_s, plan_index, template, overrides, on_expand, notes) -> Replanned:
    config = log.decode(log.topic("/tamp/config")[0])
    if template is None:
        template, robot_notes = _recorded_template(log, config)
        notes = notes + robot_notes
    options = RuntimeOptions.from_dict(config["options"]).replace(**overrides)
    requests = [(m.log_time_ns, log.decode(m)) for m in log.topic("/tamp/plan_request")]
    plans = [m.data.decode() for m in log.topic("/tamp/plan")]
    if not requests:
        raise LogError(log.path, "the run made no plan (no /tamp/plan_request messages)")
    if plan_index is not None:
        if not 0 <= plan_index < len(requests):
            raise LogError(
                log.path,
                f"the run made {len(requests)} plans (0 to {len(requests) - 1}); there is no plan {plan_index}",
            )
        chosen = plan_index
    elif at_s is None:
        chosen = 0
    else:
        before = [i for i, (t, _) in enumerate(requests) if t <= at_s * 1e9]
        if not before:
            raise LogError(
                log.path, f"no plan at or before {at_s:.3f} s (the first is at {requests[0][0] / 1e9:.3f} s)"
            )
        chosen = before[-1]
    request = requests[chosen][1]
    views = [log.decode(m) for m in log.topic("/tamp/view")][: request["view"] + 1]
    tracker = WorldTracker(template, options.seed, options.prior_margin_m)
    scene = None
    for v, msg in zip(views, view_clouds(log, views)):
        if msg is None:
            raise LogError(log.path, f"view {v['view']}: its cloud (stamp {v['stamp_ns']} ns) is not on /head/points")
        _, points, rgb = _cloud(log, msg)
        base = Pose2(*v["base"])
        T = T_world_optical(template.robot.head_camera, base)
        if v["view"] > 0:
            tracker.remember(_remembered(v, template, tracker, log.path))
        _, scene, _, _ = tracker.perceive(points, rgb, T)
        if v["view"] == 0:
            tracker.pose_index(base)  # the start, as the runtime places it
        if not 0 <= v["robot_pose"] < len(tracker.poses.poses):
            raise LogError(
                log.path,
                f"view {v['view']}: candidate {v['robot_pose']} does not exist (there are {len(tracker.poses.poses)})",
            )
        if v["view"] == request.get("seen_since_view", 0):
            tracker.forget()  # the run searched again from this view (what earlier views saw empty forgotten)
        if v["view"] >= request.get("seen_since_view", 0):
            tracker.look(scene, base, points, T)
    if scene is None:
        raise LogError(log.path, "no /tamp/view message before the plan")
    if scene.target.pose is not None or request.get("target") is not None:
        # The runtime planned with the target where it was last seen when it is hidden now, and
        # without the objects standing inside it, as `Runtime._with_known_target` does.
        scene = with_target_at(scene, scene.target.pose or Pose2(*request["target"]))[0]
    problem, plan = plan_view(
        scene,
        RobotPoses(tracker.poses.poses, request["robot_pose"]),
        tracker.seen,
        request["grasping"],
        bans_from_json(request["banned"]),
        options,
        tracker.workspace,
        on_expand,
    )
    recorded = plans[chosen] if chosen < len(plans) else None
    return Replanned(problem, plan, requests[chosen][0] / 1e9, len(views), recorded, notes)


def _replan_bag(log: RunLog, at_s, template, overrides, topics: Topics, on_expand, notes) -> Replanned:
    if template is None:
        raise LogError(
            log.path, "a ROS 2 bag says nothing of the robot, the shelf or the target: pass --scene SCENE.yaml"
        )
    clouds = log.topic(topics.cloud)
    if not clouds:
        raise LogError(
            log.path,
            f"no point clouds on {topics.cloud} (the log has: {log.summary()}); name the topic with --cloud-topic",
        )
    if at_s is not None:
        clouds = [m for m in clouds if m.log_time_ns <= at_s * 1e9]
        if not clouds:
            raise LogError(log.path, f"no point cloud on {topics.cloud} at or before {at_s:.3f} s")
    tf = TfTree()
    for topic, static in ((topics.tf, False), (topics.tf_static, True)):
        for m in log.topic(topic):
            tf.add(log.decode(m), static)
    odom = sorted(((stamp_ns(d), d) for d in (log.decode(m) for m in log.topic(topics.odom))), key=lambda x: x[0])
    notes = list(notes)
    head = template.robot.head_camera
    T_base_head = T_world_optical(head, Pose2(0.0, 0.0, 0.0))

    def base_at(t_ns: int) -> np.ndarray:
        T = tf.lookup(topics.world_frame, topics.base_frame, t_ns) if tf else None
        if T is not None:
            return T
        if not odom:
            raise LogError(
                log.path,
                f"no base pose at {t_ns / 1e9:.3f} s: /tf has no {topics.world_frame} -> {topics.base_frame} "
                f"and there is no odometry on {topics.odom} (the log has: {log.summary()})",
            )
        before = [d for s, d in odom if s <= t_ns] or [odom[0][1]]
        p, q = before[-1].pose.pose.position, before[-1].pose.pose.orientation
        return matrix((p.x, p.y, p.z), (q.x, q.y, q.z, q.w))

    options = RuntimeOptions().replace(**overrides)
    tracker = WorldTracker(template, options.seed, options.prior_margin_m)
    T_start_inv = None
    scene = obs = None
    current = 0
    for m in clouds:
        msg, points, rgb = _cloud(log, m)
        t = stamp_ns(msg)
        frame = msg.header.frame_id.lstrip("/")
        B = base_at(t)
        if T_start_inv is None:
            T_start_inv = np.linalg.inv(B)
        base = planar(T_start_inv @ B)
        T_base_cloud = tf.lookup(topics.base_frame, frame, t) if tf else None
        if T_base_cloud is None:
            T_base_cloud = T_base_head
            note = (
                f"the cloud frame {frame!r} is not connected to {topics.base_frame} in /tf: "
                "taken as the head camera's optical frame"
            )
            if note not in notes:
                notes.append(note)
        T = T_world_base(base) @ T_base_cloud
        obs, scene, _, _ = tracker.perceive(points, rgb, T)
        current = tracker.pose_index(base)
        tracker.look(scene, base, points, T)
        tracker.remember([(o.shape, o.pose) for o in scene.objects])
    problem, plan = plan_view(
        scene,
        RobotPoses(tracker.poses.poses, current),
        tracker.seen,
        obs.target_pose is not None,
        frozenset(),
        options,
        tracker.workspace,
        on_expand,
    )
    return Replanned(problem, plan, clouds[-1].log_time_ns / 1e9, len(clouds), None, tuple(notes))


def _remembered(view: dict, template: Scene, tracker: WorldTracker, source: Path) -> tuple:
    """The objects the run's world model kept from before a view (`WorldTracker.remembered`, as
    recorded with the view; a recording made before the world model kept any has none)."""
    objects = view.get("remembered", [])
    if not objects:
        return ()
    cell = dataclasses.replace(template, workspace=tracker.workspace, objects=(), target=Target(template.target.shape))
    try:
        kept = scene_from_dict({**scene_to_dict(cell), "objects": objects}, source, robot=template.robot).objects
        return tuple((o.shape, o.pose) for o in kept)
    except SceneError as exc:
        raise LogError(source, f"view {view['view']}: its remembered objects: {exc.field}: {exc.rule}") from None
