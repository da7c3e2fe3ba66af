"""The executive (thesis 4.4, DESIGN.md data flow 5): observe -> plan -> act -> check ->
re-plan, as a zenoh node against whatever ARIO driver answers on the key space.

Reads like a script of I/O steps (kiss-icp's OdometryPipeline): the algorithms live in
perception, tamp and motion. It re-plans from the observed state after every action (the
observed world is the truth; the check against the prediction is logged and counted), keeps
the space seen empty by earlier views so the search never looks twice, relocalises with
kiss-icp after each base move and corrects the base before the next arm motion, checks every
arm path against the current world model with coal before sending it, and stops the robot
on any fault.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import zenoh

from bridge import foxglove
from bridge.driver_client import DriverClient
from bridge.planner_service import plan_from_reply, remote_plan, view_request
from bridge.planning_call import (
    RuntimeOptions,
    actionable,
    alone_key,
    ban_key,
    banned_to_json,
    plan_view,
    rounded_world,
    same_world,
)
from bridge.recording import NoRecording, RunRecording
from bridge.schema import Keys, dumps, waypoint
from motion.arm import segment_time_s
from motion.base import plan_base_path
from motion.timing import MotionTimes
from perception.relocalize import Relocalizer
from perception.render import T_world_optical
from perception.tracker import WorldTracker
from perception.world_model import Observation
from tamp.actions import GraspPlace, GraspTarget, Move, Place, PushAside
from tamp.errors import DriverError, NoPlanFound, PerceptionError, TampError
from tamp.geometry import Pose2
from tamp.plan import Plan
from tamp.visibility import T_world_base
from tamp.world import RobotPoses, Scene, scene_to_dict

log = logging.getLogger("tamp.runtime")
MAX_BANNED = 50
LOOKAHEAD_PLANS = 3
"""Plans a planning call may discard because a later arm action of theirs (from where the robot
stands, in the plan's predicted world) has no motion plan, before one is followed regardless."""
PLACEMENTS_BEFORE_GRASP_BAN = 3
"""Placements of one object from one pose that may fail (no arm motion) in the same world before
its grasp from there is banned whatever the placement."""
SEARCH_RESTARTS = 1
"""Times a search that revealed every possible target pose without seeing the target starts
again from the current view alone (what earlier views saw empty is forgotten)."""
MAX_RESUMES = 3
"""Times a run resumes after losing its driver."""


@dataclass
class RunReport:
    """What happened, in simulated / robot time."""

    success: bool = False
    reason: str | None = None
    found_s: float | None = None
    grasped_s: float | None = None
    expected_found_s: float | None = None
    plans: int = 0
    """Planning calls; every one after the first is a re-plan."""
    deviations: int = 0
    events: list[str] = field(default_factory=list)

    @property
    def replans(self) -> int:
        return max(0, self.plans - 1)


@dataclass(frozen=True, eq=False)
class _Look:
    """One view as the runtime used it."""

    stamp_ns: int
    base: Pose2
    """Where the runtime believed the base stood when it placed the cloud."""
    obs: Observation
    scene: Scene
    points_world: np.ndarray
    rgb: np.ndarray
    points_optical: np.ndarray
    """The organised cloud as it came, (h, w, 3): its depth confirms what the view saw empty."""
    T_world_camera: np.ndarray
    rgb_image: np.ndarray


class Runtime:
    """Find and grasp the target with one robot."""

    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        template: Scene,
        options: RuntimeOptions = RuntimeOptions(),
        clock: Callable[[], float] | None = None,
        on_event: Callable[[str], None] | None = None,
        recording: RunRecording | None = None,
    ) -> None:
        self.session, self.keys, self.template, self.options = session, keys, template, options
        self.recording = recording or NoRecording()
        self._streams = {
            keys.odom: ("/odom", "nav_msgs/msg/Odometry"),
            keys.joint_states: ("/joint_states", "sensor_msgs/msg/JointState"),
            keys.head_points: ("/head/points", "sensor_msgs/msg/PointCloud2"),
            keys.wrist_points: ("/wrist/points", "sensor_msgs/msg/PointCloud2"),
        }
        self.client = DriverClient(session, keys, on_stream=self._on_stream, on_command=self._on_command)
        self.robot = template.robot
        self.clock = clock or (lambda: self.client.robot_time_s)
        self.on_event = on_event or (lambda _: None)
        self.report = RunReport()
        self.tracker = WorldTracker(template, options.seed, options.prior_margin_m)
        self.relocalizer = Relocalizer()
        self.believed = Pose2(0.0, 0.0, 0.0)
        """Where odometry has the base: what base commands are given in."""
        self.located = Pose2(0.0, 0.0, 0.0)
        """Where the base is in the world (relocalised): clouds are placed and arm motions planned from here."""
        self._token = None
        self._banned: set = set()
        self._place_failures: list = []  # (robot pose, object, world, placement key) of GraspPlace bans
        self._viewed: set = set()
        """(robot pose, objects to the centimetre) of every view so far."""
        self._looked_since_arm: set = set()
        """Robot poses whose views came after the last arm action: they saw the objects as they
        stand, however differently perception estimated them from each pose."""
        self._views = 0
        self._seen_since = 0
        """The first view whose empty space the world model still counts (`SEARCH_RESTARTS`)."""
        self._restarts = 0
        self._here: tuple | None = None
        """(candidate, relocalised base) and the motion layer planned from there."""
        self._target_pose: Pose2 | None = None
        """Where the target was last seen."""

    # -- the script -------------------------------------------------------------------------------

    def run(self) -> RunReport:
        self._token = self.session.liveliness().declare_token(self.keys.runtime_token)
        self._record_config()
        try:
            if not self.client.wait_for_driver(self.options.driver_wait_s):
                raise DriverError(f"no driver on {self.keys.driver_token} within {self.options.driver_wait_s:.0f} s")
            for resumes in range(MAX_RESUMES + 1):
                try:
                    self._run()
                    break
                except DriverError as exc:
                    if resumes == MAX_RESUMES or not self.client.wait_lost(2.0):
                        raise
                    # Lost mid-action: send nothing, wait (bounded) for it, then look afresh.
                    self._event(f"driver lost ({exc}); waiting up to {self.options.driver_wait_s:.0f} s for it")
                    self._status("fault", "driver lost")
                    lost_at = self.client.joint_states
                    if not self.client.wait_for_driver(self.options.driver_wait_s):
                        raise DriverError(
                            f"the driver was lost and did not come back within {self.options.driver_wait_s:.0f} s"
                        ) from None
                    self._check_arm_home(lost_at)
                    self._event("driver back: resuming from a fresh observation")
        except TampError as exc:
            self.report.reason = str(exc)
            self._event(f"fault: {exc}")
            self._status("fault")
            self._safe_stop(str(exc))
        except Exception as exc:  # a bug must still stop the robot and end the run with an account
            log.exception("runtime error")
            self.report.reason = f"internal error: {type(exc).__name__}: {exc}"
            self._event(f"fault: {self.report.reason}")
            self._status("fault")
            self._safe_stop(self.report.reason)
        finally:
            self._token.undeclare()
            self.client.close()
        return self.report

    def _check_arm_home(self, after: int) -> None:
        """A resumed run starts with the arm at home; anything else needs an operator."""
        q = self.client.fresh_joints(after, 5.0)
        if q is None:
            raise DriverError("the driver is back but publishes no joint states")
        home = dict(zip(self.robot.arm.joints, np.radians(self.robot.arm.home_deg)))
        off = max(abs(q.get(j, np.inf) - v) for j, v in home.items())
        if off > math.radians(2.0):
            raise DriverError(
                f"the driver is back with the arm {math.degrees(off):.0f} deg from home: bring it home, then start "
                "again"
            )

    def _run(self) -> None:
        opts = self.options
        self._status("observe")
        resumed = self.tracker.poses is not None
        look = self._observe()
        if resumed:
            # Resumed after losing the driver: keep the world model, place the robot again.
            look = self._relocalise(self._previous_points, look)
            self._look(look)
            self._loop(look)
            return
        self.workspace, self.poses = self.tracker.workspace, self.tracker.poses
        # The start view defines the world frame: its boards and room anchor every later
        # relocalisation, so base errors do not chain from view to view.
        self._static_map = look.points_world[~self._in_cell(look.points_world)]
        self.current = self.tracker.pose_index(look.base)
        self.poses = self.tracker.poses
        self.timer = MotionTimes.from_spec(self.robot, self.poses.poses, self.workspace, opts.seed)
        self._look(look)
        self._event(
            f"observed {len(look.scene.objects)} objects from pose {self.current}"
            + ("; the target is in view" if look.obs.target_pose else "")
        )
        self._loop(look)

    def _loop(self, look: _Look) -> None:
        opts = self.options
        obs, scene = look.obs, self._with_known_target(look.scene)
        queue: list = []  # the rest of the current plan, while the world follows its prediction
        grasping_plan = False
        for _ in range(opts.max_steps):
            grasping = scene.target.pose is not None
            if grasping and self.report.found_s is None:
                self.report.found_s = self.clock()
                self._event(
                    f"target found at ({obs.target_pose.x_m:.3f}, {obs.target_pose.y_m:.3f}) after "
                    f"{self.report.found_s:.1f} s"
                )
            if not queue or grasping != grasping_plan:
                self._status("plan")
                plan = self._plan(scene, grasping)
                self.report.plans += 1
                for _ in range(LOOKAHEAD_PLANS):
                    if self._feasible_ahead(plan.grasp_steps if grasping else plan.steps):
                        break
                    plan = self._plan(scene, grasping)
                    self.report.plans += 1
                if self.report.expected_found_s is None and plan.expected_time_s is not None:
                    self.report.expected_found_s = plan.expected_time_s
                if grasping and (plan.grasp is None or not plan.grasp["success"]):
                    if not actionable(plan, grasping):
                        raise NoPlanFound(plan.grasp["reason"] if plan.grasp else plan.reason or "no grasp plan")
                    self._event(
                        f"no grasp plan ({plan.grasp['reason']}); following the grasp search's path that clears most "
                        "of "
                        f"the target's way ({len(plan.grasp_steps)} actions), then planning again"
                    )
                queue = list(plan.grasp_steps if grasping else plan.steps)
                grasping_plan = grasping
                if not queue and not grasping and self._restarts < SEARCH_RESTARTS:
                    # Every possible pose was revealed, yet the target is not in view: a view
                    # took something for empty that was not. Search again from this view alone.
                    self._restarts += 1
                    self._seen_since = self._views - 1
                    self.tracker.forget()
                    self.tracker.look(look.scene, look.base, look.points_optical, look.T_world_camera)
                    self._viewed = {(self.current, rounded_world([(o.shape, o.pose) for o in look.scene.objects]))}
                    self._looked_since_arm = {self.current}
                    self._event(
                        "every possible target pose is revealed but the target is not in view: "
                        "forgetting what earlier views saw empty and searching again"
                    )
                    continue
                if not queue:
                    raise NoPlanFound("the plan has no action left but the target is not in view")
            robot_pose, action, objects, hidden = queue.pop(0)
            self._status("act", _describe(action))
            outcome = self._act(robot_pose, action, objects, hidden)
            if isinstance(action, GraspTarget) and outcome == "holding":
                self.report.grasped_s = self.clock()
                self.report.success = True
                self._event(f"target grasped and held after {self.report.grasped_s:.1f} s")
                self._status("done")
                return
            self._status("check")
            previous = look.points_world
            look = self._observe()
            if isinstance(action, Move):
                look = self._relocalise(previous, look)
            self._look(look)
            obs, scene = look.obs, self._with_known_target(look.scene)
            log.info(
                "observed %s",
                [(o.id, type(o.shape).__name__, round(o.pose.x_m, 3), round(o.pose.y_m, 3)) for o in scene.objects],
            )
            if outcome is None and not isinstance(action, Move):
                queue = []  # the action did not happen as planned: re-plan
            elif queue:
                matched = self._check(queue[0][2], scene, has_target=grasping_plan)
                if matched is None:
                    queue = []
                else:
                    queue[0] = (queue[0][0], queue[0][1], matched, queue[0][3])
        raise NoPlanFound(f"the target is not held after {opts.max_steps} actions")

    def _with_known_target(self, scene: Scene) -> Scene:
        """The scene with the target where it was last seen, while no view has seen through that
        place since: a grasp plan may move the robot where an object hides the target."""
        if scene.target.pose is not None:
            self._target_pose = scene.target.pose
            return scene
        if self._target_pose is None:
            return scene
        ws, p = self.workspace, self._target_pose
        ix = min(ws.shape[0] - 1, max(0, int((p.x_m - ws.min_m[0]) / ws.voxel_m)))
        iy = min(ws.shape[1] - 1, max(0, int((p.y_m - ws.min_m[1]) / ws.voxel_m)))
        if self.tracker.seen[ix, iy].any():
            self._event("the target is not where it was seen (a view saw through that place); searching again")
            self._target_pose = None
            return scene
        return dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=self._target_pose))

    # -- steps ------------------------------------------------------------------------------------

    def _observe(self) -> _Look:
        stamp, points, rgb = self.client.capture()
        return self._perceive(stamp, points, rgb)

    def _perceive(self, stamp: int, points: np.ndarray, rgb: np.ndarray) -> _Look:
        base = self.located
        T = T_world_optical(self.robot.head_camera, base)
        obs, scene, points_world, colours = self.tracker.perceive(points, rgb, T)
        return _Look(stamp, base, obs, scene, points_world, colours, points, T, rgb)

    def _look(self, look: _Look) -> None:
        """A view enters the world model: its empty space is kept, and it is recorded."""
        # The candidate the robot drove to is where it stands (relocalisation moves it by millimetres).
        self.tracker.look(
            look.scene, look.base, look.points_optical, look.T_world_camera
        )  # from where it stood: it may face away from its candidate
        self._previous_points = look.points_world  # a resumed run relocalises against it
        self._viewed.add((self.current, rounded_world([(o.shape, o.pose) for o in look.scene.objects])))
        self._looked_since_arm.add(self.current)
        self._record_view(look)

    def _revisits(self, scene: Scene | None = None) -> set:
        """Moves back to a pose that has seen the objects as they stand: its view is in the world
        model already, so the move cannot reveal what the model's prediction says it would (that
        prediction and the camera disagree there). Banned while searching, not while grasping.
        As they stand: estimated alike (within REVISIT_TOLERANCE_M), or, in `scene` (the world
        the next plan starts from), seen since the last arm action: an object seen in part is
        estimated centimetres apart from two poses (f in the closed-loop benchmark: 20 moves to and fro)."""
        n = len(self.poses.poses)
        out = {(r, ("move", to), world) for to, world in self._viewed for r in range(n) if r != to}
        if scene is not None:
            now = rounded_world([(o.shape, o.pose) for o in scene.objects])
            out |= {(r, ("move", to), now) for to in self._looked_since_arm for r in range(n) if r != to}
        return out

    def _plan(self, scene: Scene, grasping: bool) -> Plan:
        t0 = time.perf_counter()
        target = scene.target.pose
        banned = self._banned if grasping else self._banned | self._revisits(scene)
        request = {
            "plan": self.report.plans,
            "view": self._views - 1,
            "seen_since_view": self._seen_since,
            "robot_pose": self.current,
            "grasping": grasping,
            "banned": banned_to_json(banned),
            "target": None if target is None else [target.x_m, target.y_m, target.yaw_deg],
        }
        self._record("/tamp/plan_request", "tamp.PlanRequest", request)  # first: a call that fails can be replayed
        poses = RobotPoses(self.poses.poses, self.current)
        where = ""
        if self.options.planner_via == "zenoh":
            req = view_request(scene, poses, self.tracker.seen, grasping, banned, self.options, self.workspace)
            reply = remote_plan(
                self.session,
                req.pop("scene"),
                req.pop("options"),
                timeout_s=2 * self.options.time_limit_s + 30.0,
                extra=req,
            )
            where = f" by worker {reply.get('stats', {}).get('worker', '?')}"
            plan = plan_from_reply(reply, scene, grasping)
        else:
            _, plan = plan_view(scene, poses, self.tracker.seen, grasping, banned, self.options, self.workspace)
        text = plan.to_json(timing=False)
        self.session.put(self.keys.plan, text.encode())
        self._record("/tamp/plan", "tamp.Plan", text)
        if plan.stats.get("reach") == "coal":
            where += " with coal's exact reach (the corridor's left nothing to do)"
        self._event(
            f"planned{where} in {time.perf_counter() - t0:.2f} s: "
            + (", ".join(_describe(step[1]) for step in (plan.grasp_steps or plan.steps)) or "nothing to do")
            + (
                f" (expected time to find {plan.expected_time_s:.0f} s)"
                if plan.expected_time_s and not plan.grasp_steps
                else ""
            )
        )
        if not plan.success and not grasping and plan.partial:
            # No plan reveals all of HT within the limits; the most revealing part of the search
            # still beats stopping: act, look, re-plan from what is then seen.
            self._event(
                f"no complete plan ({plan.reason}); following the search's most revealing path "
                f"({len(plan.partial)} actions, {plan.partial_revealed:.0%} of the possible target poses)"
            )
            return plan
        if not plan.success and not plan.grasp_steps:
            raise NoPlanFound(plan.reason or "no plan")
        return plan

    def _feasible_ahead(self, steps) -> bool:
        """Whether the plan's arm actions after the first, up to its next move, have motion plans
        in the worlds the plan predicts for them; the first that has none is banned. The first
        action is checked when it is executed: a plan is not followed into a step known to fail."""
        for robot_pose, action, objects, hidden in steps[1:]:
            if isinstance(action, Move):
                return True
            _, failed = self._timer_here().arm_plan(robot_pose, action, objects, hidden=hidden)
            if failed is not None:
                self._ban(robot_pose, action, objects, failed)
                self._event(
                    f"{_describe(action)} (later in the plan): no collision-free arm motion in the predicted world; "
                    "re-planning without it"
                )
                return False
        return True

    def _ban(self, robot_pose: int, action, objects, failed: str) -> bool:
        """Remove an infeasible action from later plans; True when it is the whole grasp of a
        grasp-and-place (no placement of it from here). `failed` names the motion that has no
        plan ("grasp": the grasp itself), or is "closed" when the fingers closed on nothing."""
        if len(self._banned) >= MAX_BANNED:
            raise NoPlanFound(
                f"{_describe(action)}: no collision-free arm motion, and {MAX_BANNED} others failed before"
            )
        # Fingers that close on nothing: the object and the approach alone decide that, not what
        # stands around it (the target's grasp is not given up so: it is re-estimated as the
        # robot approaches it).
        world = rounded_world(objects)
        closed = failed == "closed" and isinstance(action, GraspPlace)
        failed = "grasp" if failed == "closed" else failed
        whole = failed == "grasp" and isinstance(action, GraspPlace)
        if isinstance(action, GraspPlace) and not whole:
            # The grasp holds, but wherever it is put the arm cannot make the rest (a long box
            # turned in the hand, g trials 2 and 9 in the closed-loop benchmark: 15 placements refused one by one):
            # after PLACEMENTS_BEFORE_GRASP_BAN of them, the grasp from here is given up.
            same = {
                key
                for r, obj, seen, key in self._place_failures
                if r == robot_pose and obj == action.obj and same_world(world, seen)
            }
            self._place_failures.append((robot_pose, action.obj, world, ban_key(action)))
            whole = len(same | {ban_key(action)}) >= PLACEMENTS_BEFORE_GRASP_BAN
            if whole:
                self._event(
                    f"object {action.obj + 1}: {PLACEMENTS_BEFORE_GRASP_BAN} placements of it from pose {robot_pose} "
                    "have no arm motion; "
                    "not grasping it from there while the shelf stands as it does"
                )
        self._banned.add((robot_pose, ("grasp", action.obj) if whole else ban_key(action), world))
        alone = alone_key(action, objects) if failed == "grasp" else None
        if alone is not None:
            # Does the grasp fail with nothing else in the shelf (a board, the reach)? Then no
            # rearrangement of the others helps while the object stands where it stands.
            key, objs = alone
            single = GraspPlace(0, action.place) if isinstance(action, GraspPlace) else action
            if closed or self._timer_here().arm_plan(robot_pose, single, objs)[1] == "grasp":
                self._banned.add((robot_pose, key, rounded_world(objs)))
        return whole

    def _act(self, robot_pose: int, action, objects, hidden=()):
        """Execute one action, its arm kept out of `hidden` (where the target may still stand);
        returns the predicted object poses after it (or "holding")."""
        if isinstance(action, Move):
            target = self.poses.poses[action.to_pose]
            self._goto(target)
            self.current = action.to_pose
            self._event(f"moved to pose {action.to_pose}")
            return None
        paths, failed = self._timer_here().arm_plan(robot_pose, action, objects, hidden=hidden)
        if paths is None:
            whole = self._ban(robot_pose, action, objects, failed)
            self._event(
                f"{_describe(action)}: no collision-free arm motion in the perceived world"
                + (" (the grasp itself: no placement of it from here)" if whole else "")
                + "; re-planning without it"
            )
            return None
        g = self.robot.gripper
        # Open as far as the motion plan assumed (pre-shaped to the object), not wider: wider
        # fingers would sweep space the plan never checked.
        open_w, closed_w = (
            min(g.spread_max_m, self.timer.finger_gap_m(robot_pose, action, objects) or g.spread_max_m),
            0.0,
        )
        if isinstance(action, PushAside):
            self._gripper(closed_w)
        elif not isinstance(action, Place):
            self._gripper(open_w)
        holding = False
        for name, path, world in paths:
            # Re-checked with coal before it is sent (at the resolution the motion layer verified it).
            if not all(world.segment_free(a, b, self.timer.verify_step_rad) for a, b in zip(path[:-1], path[1:])):
                raise NoPlanFound(f"{_describe(action)}: {name} collides with the current world model; not sent")
            self._arm(path)
            if name == "approach" and isinstance(action, (GraspPlace, GraspTarget)):
                holding = self._gripper(closed_w)
                if not holding:
                    # The same grasp would close on nothing again, whatever stands around the
                    # object (g trial 9 in the closed-loop benchmark: a box the contact rotation cannot turn, tried
                    # from every pose): not from here while it stands where it stands.
                    self._ban(robot_pose, action, objects, "closed")
                    self._event(f"{_describe(action)}: the grasp closed on nothing; re-planning without it")
                    self._arm(path[::-1])
                    self._gripper(open_w)
                    self._looked_since_arm = set()  # the fingers may have moved it
                    return None
            if name == "lower":
                self._gripper(open_w)
        if isinstance(action, PushAside):
            self._gripper(open_w)
        self._looked_since_arm = set()
        self._event(f"{_describe(action)} done")
        if isinstance(action, GraspTarget):
            return "holding" if holding else None
        predicted = list(objects)
        if isinstance(action, (GraspPlace, Place)):
            predicted[action.obj] = (objects[action.obj][0], action.place)
        elif isinstance(action, PushAside):
            predicted[action.obj] = (objects[action.obj][0], action.to)
        return predicted

    def _relocalise(self, previous_world: np.ndarray, look: _Look, correct: bool = True) -> _Look:
        """Where the base really is: the view placed again from there; a base off its candidate by
        more than the tolerance is driven back first (once) and the new view relocalised too."""
        # The scan in the base frame: undo the pose the points were placed with.
        T_bw = np.linalg.inv(T_world_base(look.base))
        scan_base = look.points_world @ T_bw[:3, :3].T + T_bw[:3, 3]
        # Map: the start view's static structure (exact frame) and the previous view's objects
        # (they have not moved since, and they tell the shelf's aliased positions apart).
        map_world = np.vstack([self._static_map, previous_world[self._in_cell(previous_world)]])
        try:
            r = self.relocalizer.relocalize(map_world, scan_base, look.base)
        except PerceptionError as exc:
            self._event(f"relocalisation failed ({exc}); keeping odometry")
            return look
        if r.correction_m > self.options.max_correction_m or r.correction_deg > self.options.max_correction_deg:
            self._event(
                f"relocalisation {r.correction_m * 1000:.0f} mm / {r.correction_deg:.1f} deg from odometry is "
                "implausible; keeping odometry"
            )
            return look
        target = self.poses.poses[self.current]
        off_m = math.hypot(r.pose.x_m - target.x_m, r.pose.y_m - target.y_m)
        off_deg = abs((r.pose.yaw_deg - target.yaw_deg + 180) % 360 - 180)
        self._event(f"relocalised: {off_m * 1000:.1f} mm, {off_deg:.2f} deg from pose {self.current}")
        if not correct or (off_m <= self.options.base_tolerance_m and off_deg <= self.options.base_tolerance_deg):
            self.located = r.pose
            return self._perceive(look.stamp_ns, look.points_optical, look.rgb_image)
        # Drive the difference out (in odometry's frame), then look again and place that view.
        odom = self.believed
        goal = Pose2(
            target.x_m + odom.x_m - r.pose.x_m,
            target.y_m + odom.y_m - r.pose.y_m,
            target.yaw_deg + odom.yaw_deg - r.pose.yaw_deg,
        )
        self.client.command(
            self.keys.base_goto, {"path": [waypoint(goal.x_m, goal.y_m, goal.yaw_deg)], "timeout_s": 30.0}
        )
        self.believed = goal
        # It stood at r.pose and drove the difference out: it stands at the candidate, up to this
        # motion's own error, which the next relocalisation measures (when that one fails, this is
        # the best estimate; the view's pose before the correction was off by the whole of it).
        self.located = target
        self._event("base corrected")
        return self._relocalise(previous_world, self._observe(), correct=False)

    def _timer_here(self) -> MotionTimes:
        """The motion layer for the base where it is (relocalised), not where its candidate is:
        millimetres and tenths of a degree at the base are centimetres at the gripper."""
        c = self.poses.poses[self.current]
        if (
            math.hypot(self.located.x_m - c.x_m, self.located.y_m - c.y_m) < 1e-4
            and abs((self.located.yaw_deg - c.yaw_deg + 180) % 360 - 180) < 0.01
        ):
            return self.timer
        key = (self.current, self.located)
        if self._here is None or self._here[0] != key:
            # Kept while the base stays put: executing, looking ahead and banning ask it in turn.
            poses = list(self.poses.poses)
            poses[self.current] = self.located
            self._here = (key, MotionTimes.from_spec(self.robot, poses, self.workspace, self.options.seed))
        return self._here[1]

    def _in_cell(self, points_world: np.ndarray) -> np.ndarray:
        lo = np.asarray(self.workspace.min_m) + [0.0, 0.015, 0.006]
        hi = np.asarray(self.workspace.max_m) - 0.015
        return np.all((points_world > lo) & (points_world < hi), axis=1)

    # -- commands -----------------------------------------------------------------------------------

    def _goto(self, target: Pose2) -> None:
        path = plan_base_path(self.believed, target, self.workspace, self.timer.base_limits, self.options.seed)
        if path is None:
            raise NoPlanFound(f"no base path to {target}")
        self.client.command(
            self.keys.base_goto,
            {"path": [waypoint(p.x_m, p.y_m, p.yaw_deg) for p in path[1:] or path], "timeout_s": 60.0},
        )
        self.believed = self.located = target

    def _arm(self, path: list[np.ndarray]) -> None:
        t, points = 0.0, [{"q": [float(v) for v in path[0]], "t": 0.0}]
        for a, b in zip(path[:-1], path[1:]):
            t += segment_time_s(a, b, self.timer.arm_limits)
            points.append({"q": [float(v) for v in b], "t": t})
        self.client.command(
            self.keys.arm_execute, {"joint_names": list(self.robot.arm.joints), "points": points, "timeout_s": t + 30.0}
        )

    def _gripper(self, width_m: float) -> bool:
        return bool(self.client.command(self.keys.gripper, {"width_m": width_m, "effort": 1.0}).get("holding"))

    def _check(self, predicted, scene: Scene, has_target: bool):
        """The predicted objects (the plan's next step) matched to the observed ones, in the plan's
        order with the observed poses; None when some object is off by more than the tolerance."""
        observed = [(o.shape, o.pose) for o in scene.objects]
        if has_target:
            if scene.target.pose is None:
                self.report.deviations += 1
                self._event("check: the target is out of view again; re-planning")
                return None
            observed.append((scene.target.shape, scene.target.pose))
        if len(observed) != len(predicted):
            self.report.deviations += 1
            self._event(f"check: {len(observed)} objects seen, the plan expects {len(predicted)}; re-planning")
            return None
        xy = np.array([[p.x_m, p.y_m] for _, p in observed])
        out, used, worst = [], set(), 0.0
        for _, pose in predicted:
            d = np.linalg.norm(xy - [pose.x_m, pose.y_m], axis=1)
            d[list(used)] = np.inf
            k = int(np.argmin(d))
            used.add(k)
            worst = max(worst, float(d[k]))
            out.append(observed[k])
        if worst > self.options.check_tolerance_m:
            self.report.deviations += 1
            self._event(f"check: an object is {worst * 1000:.0f} mm from its predicted pose; re-planning")
            return None
        return tuple(out)

    def _safe_stop(self, reason: str) -> None:
        try:
            self.client.command(self.keys.stop, {"reason": reason[:200]}, timeout_s=2.0)
        except TampError:
            log.warning("stop command not answered")

    def _status(self, phase: str, action: str | None = None) -> None:
        now = self.clock()
        status = {"phase": phase, "action": action, "elapsed_s": round(now, 3)}
        self.session.put(self.keys.status, dumps(status))
        self.recording.json("/tamp/status", "tamp.Status", status, int(now * 1e9))

    def _event(self, text: str) -> None:
        now = self.clock()
        line = f"[{now:7.1f} s] {text}"
        self.report.events.append(line)
        self.recording.json("/tamp/events", "tamp.Event", {"time_s": now, "text": text}, int(now * 1e9))
        self.on_event(line)

    # -- recording -----------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return int(self.clock() * 1e9)

    def _record(self, topic: str, schema: str, data) -> None:
        """A JSON message at the robot's time; without a recording the clock is not even read
        (on the simulator it is a query)."""
        if self.recording.active:
            self.recording.json(topic, schema, data, self._now_ns())

    def _on_stream(self, key: str, payload: bytes, stamp_ns: int) -> None:
        topic, msgtype = self._streams[key]
        self.recording.ros(topic, msgtype, payload, stamp_ns)

    def _on_command(self, key: str, request: dict, reply: dict | None, error: str | None, round_trip_s: float) -> None:
        self._record(
            "/tamp/commands",
            "tamp.Command",
            {
                "key": key,
                "request": request,
                "reply": reply,
                "error": error,
                "round_trip_ms": round(round_trip_s * 1000, 3),
            },
        )

    def _record_config(self) -> None:
        scene = scene_to_dict(self.template)
        scene["robot"] = str(self.template.robot.source)
        robot_file = self.template.robot.source
        self.recording.config(
            {
                "options": asdict(self.options),
                "scene": scene,
                "robot": self.keys.robot,
                "robot_file": {
                    "path": str(robot_file),
                    "text": robot_file.read_text() if robot_file.is_file() else None,
                },
            }
        )
        T_base_optical = T_world_optical(self.robot.head_camera, Pose2(0.0, 0.0, 0.0))
        self.recording.tf(0, [(foxglove.BASE_FRAME, "head_camera_optical", T_base_optical)], static=True)

    def _record_view(self, look: _Look) -> None:
        self._views += 1
        if not self.recording.active:
            return
        try:
            self._write_view(look)
        except Exception:  # a recording must never stop the robot's task
            log.exception("recording view %d failed", self._views - 1)

    def _write_view(self, look: _Look) -> None:
        t = self._now_ns()
        self.recording.json(
            "/tamp/view",
            "tamp.View",
            {
                "view": self._views - 1,
                "stamp_ns": look.stamp_ns,
                "base": [look.base.x_m, look.base.y_m, look.base.yaw_deg],
                "robot_pose": self.current,
                "target_seen": look.obs.target_pose is not None,
            },
            t,
        )
        self.recording.json("/tamp/world", "tamp.Scene", scene_to_dict(look.scene), t)
        self.recording.tf(look.stamp_ns, [(foxglove.WORLD_FRAME, foxglove.BASE_FRAME, T_world_base(look.base))])
        self.recording.json(
            "/foxglove/tf", "foxglove.FrameTransform", foxglove.frame_transform(look.stamp_ns, look.base), look.stamp_ns
        )
        boards = [(np.asarray(lo), np.asarray(hi)) for lo, hi in self.workspace.boards()]
        self.recording.json(
            "/foxglove/scene",
            "foxglove.SceneUpdate",
            foxglove.scene_update(look.stamp_ns, look.scene, boards, look.obs.target_pose is not None),
            look.stamp_ns,
        )
        step = max(1, len(look.points_world) // 40000)
        self.recording.json(
            "/foxglove/points",
            "foxglove.PointCloud",
            foxglove.point_cloud(look.stamp_ns, look.points_world[::step], look.rgb[::step]),
            look.stamp_ns,
        )


def _describe(action) -> str:
    if isinstance(action, Move):
        return f"move to pose {action.to_pose}"
    if isinstance(action, GraspPlace):
        return f"grasp object {action.obj + 1} and place it at ({action.place.x_m:.3f}, {action.place.y_m:.3f})"
    if isinstance(action, Place):
        return f"place object {action.obj + 1}"
    if isinstance(action, PushAside):
        return f"push object {action.obj + 1} {'ccw' if action.direction > 0 else 'cw'} by {action.angle_deg:g} deg"
    return "grasp the target"


def sim_clock(session: zenoh.Session, keys: Keys) -> Callable[[], float]:
    """Simulated time from the simulated driver's truth queryable (0 when it does not answer)."""

    def now() -> float:
        for reply in session.get(keys.sim_truth, timeout=2.0):
            if reply.ok is not None:
                return float(json.loads(reply.ok.payload.to_bytes())["sim_time_s"])
        return 0.0

    return now
