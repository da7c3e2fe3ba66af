"""The executive (thesis 4.4, DESIGN.md data flow 5): observe -> plan -> act -> check ->
re-plan, as a zenoh node against whatever ARIO driver answers on the key space.

Reads like a script of I/O steps (kiss-icp's OdometryPipeline): the algorithms live in
perception, tamp and motion; the planning call in `bridge.planning_call`, what execution
learns in `bridge.failure_memory`, one action's commands in `bridge.executor`, relocalisation
in `bridge.localise`, the recording in `bridge.run_recorder`. It re-plans from the observed
state after every action (the observed world is the truth; the check against the prediction
is logged and counted), keeps the space seen empty by earlier views so the search never looks
twice, relocalises after each base move and corrects the base before the next arm motion,
checks every arm path against the current world model with coal before sending it, and stops
the robot on any fault.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable

import numpy as np
import zenoh

from bridge.driver_client import DriverClient
from bridge.executor import Executor, Outcome, Result, first_infeasible
from bridge.failure_memory import PLACEMENTS_BEFORE_GRASP_BAN, FailureMemory, bans_to_json
from bridge.localise import Localiser, correction, offset
from bridge.look import Look, next_view
from bridge.planner_service import plan_view_remotely
from bridge.planning_call import RuntimeOptions, actionable, plan_ahead, plan_view
from bridge.prediction_check import match_prediction
from bridge.recording import RunRecording
from bridge.run_recorder import RunRecorder
from bridge.run_report import RunReport
from bridge.schema import Keys, dumps
from motion.timing import MotionTimes
from perception.relocalize import ViewCoverage
from perception.render import T_world_optical
from perception.target_fit import with_target_at
from perception.tracker import WorldTracker
from perception.workspace import prior_warning
from tamp.actions import Move, describe
from tamp.errors import DriverError, NoPlanFound, TampError
from tamp.geometry import Pose2
from tamp.plan import Plan, PlanStep
from tamp.world import RobotPoses, Scene

log = logging.getLogger("tamp.runtime")
LOOKAHEAD_PLANS = 3
"""Plans a planning call may discard because a later arm action of theirs (from where the robot
stands, in the plan's predicted world) has no motion plan, before one is followed regardless."""
SEARCH_RESTARTS = 1
"""Times a search that revealed every possible target pose without seeing the target starts
again from the current view alone (what earlier views saw empty is forgotten)."""
MAX_RESUMES = 3
"""Times a run resumes after losing its driver."""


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
        self.robot = template.robot
        self.clock = clock or (lambda: self.client.robot_time_s)
        # The recorder before the client: the driver's streams arrive as soon as it subscribes.
        self.recorder = RunRecorder(recording, self.clock, keys)
        self.client = DriverClient(session, keys, on_stream=self._on_stream, on_command=self._on_command)
        self.on_event = on_event or (lambda _: None)
        self.report = RunReport()
        self.tracker = WorldTracker(template, options.seed, options.prior_margin_m)
        self.executor = Executor(self.client, keys, self.robot, options.seed)
        self.believed = Pose2(0.0, 0.0, 0.0)
        """Where odometry has the base: what base commands are given in."""
        self.located = Pose2(0.0, 0.0, 0.0)
        """Where the base is in the world (relocalised): clouds are placed and arm motions planned from here."""
        # Set by the start view (`_start`): the cell, the candidate poses and the motion layer.
        self.workspace = self.poses = self.timer = self.localiser = self.memory = None
        self.current = 0
        self._previous: Look | None = None
        """The last view: a resumed run relocalises against it."""
        self._views = 0
        self._seen_since = 0
        """The first view whose empty space the world model still counts (`SEARCH_RESTARTS`)."""
        self._restarts = 0
        self._looked_from: set[int] = set()
        """The candidates whose views entered the world model since the search began (again)."""
        self._here: tuple | None = None
        """(candidate, relocalised base) and the motion layer planned from there."""
        self._target_pose: Pose2 | None = None
        """Where the target was last seen."""

    # -- the script -------------------------------------------------------------------------------

    def run(self) -> RunReport:
        self._token = self.session.liveliness().declare_token(self.keys.runtime_token)
        self.recorder.config(self.options.to_dict(), self.template, self.keys.robot)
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
                    self.executor.check_arm_home(lost_at)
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

    def _run(self) -> None:
        self._status("observe")
        look = self._observe()
        if self._previous is not None:
            # Resumed after losing the driver: keep the world model, place the robot again.
            look = self._relocalise(self._previous, look)
        else:
            self._start(look)
        self._look(look)
        if self._views == 1:
            self._event(
                f"observed {len(look.scene.objects)} objects from pose {self.current}"
                + ("; the target is in view" if look.obs.target_pose else "")
            )
        self._loop(look)

    def _start(self, look: Look) -> None:
        """The start view defines the world frame: its boards and room anchor every later
        relocalisation, so base errors do not chain from view to view."""
        self.workspace = self.tracker.workspace
        self.localiser = Localiser(
            self.workspace,
            look.points_world,
            self.options.max_correction_m,
            self.options.max_correction_deg,
            coverage=ViewCoverage.of_view(look.points_optical, look.T_world_camera, self.robot.head_camera),
        )
        self.current = self.tracker.pose_index(look.base)
        self.poses = self.tracker.poses
        self.memory = FailureMemory(len(self.poses.poses))
        self.timer = MotionTimes.from_spec(self.robot, self.poses.poses, self.workspace, self.options.seed)

    def _loop(self, look: Look) -> None:
        opts = self.options
        obs, scene = look.obs, self._with_known_target(look.scene)
        queue: list[PlanStep] = []  # the rest of the current plan, while the world follows its prediction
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
                plan = self._plan_ahead(scene, grasping)
                queue = list(plan.grasp_steps if grasping else plan.steps)
                grasping_plan = grasping
                if not queue and not grasping and self._restarts < SEARCH_RESTARTS:
                    self._restart_search(look)
                    continue
                if not queue and not grasping:
                    queue = self._look_elsewhere(look.objects)
                if not queue:
                    raise NoPlanFound("the plan has no action left but the target is not in view")
            step = queue.pop(0)
            self._status("act", describe(step.action))
            outcome = self._act(step)
            if outcome.result is Result.HOLDING:
                self.report.grasped_s = self.clock()
                self.report.success = True
                self._event(f"target grasped and held after {self.report.grasped_s:.1f} s")
                self._status("done")
                return
            self._status("check")
            if outcome.predicted is not None:
                # Where the plan put things (a grasp plan's objects end with the target): a view
                # that cannot see them keeps them there.
                self.tracker.remember(outcome.predicted[: len(outcome.predicted) - int(grasping_plan)])
            previous = look
            look = self._observe()
            if isinstance(step.action, Move):
                look = self._relocalise(previous, look)
            self._look(look)
            obs, scene = look.obs, self._with_known_target(look.scene)
            log.info(
                "observed %s",
                [(o.id, type(o.shape).__name__, round(o.pose.x_m, 3), round(o.pose.y_m, 3)) for o in scene.objects],
            )
            if outcome.predicted is None:
                queue = []  # the action did not happen as planned: re-plan
            elif queue:
                matched = self._check(queue[0].objects, scene, has_target=grasping_plan)
                queue = [] if matched is None else [dataclasses.replace(queue[0], objects=matched), *queue[1:]]
        raise NoPlanFound(f"the target is not held after {opts.max_steps} actions")

    def _plan_ahead(self, scene: Scene, grasping: bool) -> Plan:
        """A plan to follow (`bridge.planning_call.plan_ahead`): none is followed into a later arm
        action known to have no motion plan."""
        followed = plan_ahead(lambda: self._plan(scene, grasping), self._infeasible_ahead, grasping, LOOKAHEAD_PLANS)
        plan = followed.plan
        self.report.plans += followed.calls
        if followed.note:
            self._event(followed.note)
        if self.report.expected_found_s is None and plan.expected_time_s is not None:
            self.report.expected_found_s = plan.expected_time_s
        if grasping and (plan.grasp is None or not plan.grasp["success"]):
            if not actionable(plan, grasping):
                raise NoPlanFound(plan.grasp["reason"] if plan.grasp else plan.reason or "no grasp plan")
            self._event(
                f"no grasp plan ({plan.grasp['reason']}); following the grasp search's path that clears most of "
                f"the target's way ({len(plan.grasp_steps)} actions), then planning again"
            )
        return plan

    def _restart_search(self, look: Look) -> None:
        """Every possible pose was revealed, yet the target is not in view: a view took something
        for empty that was not. Search again from this view alone."""
        self._restarts += 1
        self._seen_since = self._views - 1
        self._looked_from = {self.current}
        self.tracker.forget()
        self.tracker.look(look.scene, look.base, look.points_optical, look.T_world_camera)
        self.memory.restart_views(self.current, look.objects)
        self._event(
            "every possible target pose is revealed but the target is not in view: "
            "forgetting what earlier views saw empty and searching again"
        )

    def _look_elsewhere(self, objects: tuple) -> list[PlanStep]:
        """The search found nothing left: a move to look from the nearest candidate not looked from
        since it began again (another view may part the target from what hides it), or none."""
        to = next_view(self.poses.poses, self.current, frozenset(self._looked_from))
        if to is not None:
            self._event(f"nothing left to search but the target is not in view: looking from pose {to}")
        return [] if to is None else [PlanStep(self.current, Move(to), objects)]

    def _with_known_target(self, scene: Scene) -> Scene:
        """The scene with the target where it was last seen, while no view has seen through that
        place since (a grasp plan may move the robot where an object hides the target), without
        the objects standing inside it (`with_target_at`: the target seen in part)."""
        if scene.target.pose is not None:
            self._target_pose = scene.target.pose
        elif self._target_pose is None:
            return scene
        elif self.tracker.seen_through(self._target_pose.x_m, self._target_pose.y_m):
            self._event("the target is not where it was seen (a view saw through that place); searching again")
            self._target_pose = None
            return scene
        placed, parts = with_target_at(scene, self._target_pose)
        if parts:
            self._event(f"{', '.join(parts)} inside the target's footprint: the target seen in part")
        return placed

    # -- steps ------------------------------------------------------------------------------------

    def _observe(self) -> Look:
        stamp, points, rgb = self.client.capture()
        return self._perceive(stamp, points, rgb)

    def _perceive(self, stamp: int, points: np.ndarray, rgb: np.ndarray) -> Look:
        base = self.located
        T = T_world_optical(self.robot.head_camera, base)
        obs, scene, points_world, colours = self.tracker.perceive(points, rgb, T)
        if obs.cell_from_prior:
            self._event(prior_warning(obs.cell_from_prior))
        return Look(stamp, base, obs, scene, points_world, colours, points, T, rgb)

    def _look(self, look: Look) -> None:
        """A view enters the world model (from where it stood: it may face away from its
        candidate): its empty space is kept, and it is recorded."""
        self.tracker.look(look.scene, look.base, look.points_optical, look.T_world_camera)
        self._looked_from.add(self.current)
        self._previous = look
        self.memory.viewed(self.current, look.objects)
        self.recorder.view(self._views, look, self.current, self.workspace, self.tracker.remembered)
        self.tracker.remember(look.objects)
        self._views += 1

    def _plan(self, scene: Scene, grasping: bool) -> Plan:
        t0 = time.perf_counter()
        target = scene.target.pose
        banned = self.memory.bans if grasping else self.memory.excluded((o.shape, o.pose) for o in scene.objects)
        request = {
            "plan": self.report.plans,
            "view": self._views - 1,
            "seen_since_view": self._seen_since,
            "robot_pose": self.current,
            "grasping": grasping,
            "banned": bans_to_json(banned),
            "target": None if target is None else [target.x_m, target.y_m, target.yaw_deg],
        }
        self.recorder.json("/tamp/plan_request", "tamp.PlanRequest", request)  # first: a failed call can be replayed
        poses = RobotPoses(self.poses.poses, self.current)
        where = ""
        if self.options.planner_via == "zenoh":
            plan, worker = plan_view_remotely(
                self.session, scene, poses, self.tracker.seen, grasping, banned, self.options, self.workspace
            )
            where = f" by worker {worker}"
        else:
            _, plan = plan_view(scene, poses, self.tracker.seen, grasping, banned, self.options, self.workspace)
        text = plan.to_json(timing=False)
        self.session.put(self.keys.plan, text.encode())
        self.recorder.json("/tamp/plan", "tamp.Plan", text)
        if plan.stats.get("reach") == "coal":
            where += " with coal's exact reach (the corridor's left nothing to do)"
        self._event(
            f"planned{where} in {time.perf_counter() - t0:.2f} s: "
            + (", ".join(describe(s.action) for s in (plan.grasp_steps or plan.steps)) or "nothing to do")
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

    def _infeasible_ahead(self, steps: tuple[PlanStep, ...]) -> int | None:
        """The index of the plan's first arm action after the first, up to its next move, that has
        no motion plan in the world the plan predicts for it (it is banned), or None. A plan is not
        followed into a step known to fail."""
        infeasible = first_infeasible(steps, self._timer_here())
        if infeasible is None:
            return None
        step, failed = infeasible
        self._ban(step, failed)
        self._event(
            f"{describe(step.action)} (later in the plan): no collision-free arm motion in the predicted world; "
            "re-planning without it"
        )
        return next(i for i, s in enumerate(steps) if s is step)

    def _ban(self, step: PlanStep, failed: str) -> bool:
        """The failure remembered; True when it bans the whole grasp of a grasp-and-place."""
        timer = self._timer_here()
        whole = self.memory.record_failure(
            step.robot_pose,
            step.action,
            step.objects,
            failed,
            lambda action, objects: timer.arm_plan(step.robot_pose, action, objects)[1] == "grasp",
        )
        if whole and failed not in ("grasp", "closed"):
            self._event(
                f"object {step.action.obj + 1}: {PLACEMENTS_BEFORE_GRASP_BAN} placements of it from pose "
                f"{step.robot_pose} have no arm motion; "
                "not grasping it from there while the shelf stands as it does"
            )
        return whole

    def _act(self, step: PlanStep) -> Outcome:
        """Execute one action."""
        action = step.action
        if isinstance(action, Move):
            target = self.poses.poses[action.to_pose]
            self.executor.drive(self.believed, target, self.workspace, self.timer.base_limits)
            self.believed = self.located = target
            self.current = action.to_pose
            self._event(f"moved to pose {action.to_pose}")
            return Outcome(Result.MOVED, predicted=step.objects)
        outcome = self.executor.arm_action(step, self._timer_here())
        if outcome.result is Result.NO_MOTION:
            whole = self._ban(step, outcome.failed)
            self._event(
                f"{describe(action)}: no collision-free arm motion in the perceived world"
                + (" (the grasp itself: no placement of it from here)" if whole else "")
                + "; re-planning without it"
            )
            return outcome
        self.memory.arm_moved()  # the fingers may have moved what they touched
        if outcome.result is Result.CLOSED_ON_NOTHING:
            # The same grasp would close on nothing again, whatever stands around the object: not
            # from here while it stands where it stands.
            self._ban(step, "closed")
            self._event(f"{describe(action)}: the grasp closed on nothing; re-planning without it")
            return outcome
        self._event(f"{describe(action)} done")
        return outcome

    def _relocalise(self, previous: Look, look: Look, correct: bool = True) -> Look:
        """Where the base really is: the view placed again from there; a base off its candidate by
        more than the tolerance is driven back first (once) and the new view relocalised too."""
        fix = self.localiser.locate(previous.points_world, look.points_world, look.base)
        if fix.pose is None:
            self._event(fix.note)
            return look
        candidate = self.poses.poses[self.current]
        off_m, off_deg = offset(fix.pose, candidate)
        self._event(f"relocalised: {off_m * 1000:.1f} mm, {off_deg:.2f} deg from pose {self.current}")
        if not correct or (off_m <= self.options.base_tolerance_m and off_deg <= self.options.base_tolerance_deg):
            self.located = fix.pose
            return self._perceive(look.stamp_ns, look.points_optical, look.rgb_image)
        # Drive the difference out (in odometry's frame), then look again and place that view.
        fixed = correction(candidate, self.believed, fix.pose)
        self.executor.nudge(fixed.goal_odom)
        self.believed, self.located = fixed.goal_odom, fixed.located
        self._event("base corrected")
        return self._relocalise(previous, self._observe(), correct=False)

    def _timer_here(self) -> MotionTimes:
        """The motion layer for the base where it is (relocalised), not where its candidate is:
        millimetres and tenths of a degree at the base are centimetres at the gripper."""
        off_m, off_deg = offset(self.located, self.poses.poses[self.current])
        if off_m < 1e-4 and off_deg < 0.01:
            return self.timer
        key = (self.current, self.located)
        if self._here is None or self._here[0] != key:
            # Kept while the base stays put: executing, looking ahead and banning ask it in turn.
            poses = list(self.poses.poses)
            poses[self.current] = self.located
            self._here = (key, MotionTimes.from_spec(self.robot, poses, self.workspace, self.options.seed))
        return self._here[1]

    def _check(self, predicted, scene: Scene, has_target: bool):
        """The plan's next step's objects as observed, or None (a deviation) to re-plan."""
        observed = [(o.shape, o.pose) for o in scene.objects]
        if has_target:
            if scene.target.pose is None:
                self.report.deviations += 1
                self._event("check: the target is out of view again; re-planning")
                return None
            observed.append((scene.target.shape, scene.target.pose))
        match = match_prediction(predicted, observed, self.options.check_tolerance_m)
        if match.objects is None:
            self.report.deviations += 1
            self._event(f"check: {match.reason}; re-planning")
        return match.objects

    # -- reporting ----------------------------------------------------------------------------------

    def _safe_stop(self, reason: str) -> None:
        try:
            self.executor.stop(reason)
        except TampError:
            log.warning("stop command not answered")

    def _status(self, phase: str, action: str | None = None) -> None:
        now = self.clock()
        status = {"phase": phase, "action": action, "elapsed_s": round(now, 3)}
        self.session.put(self.keys.status, dumps(status))
        self.recorder.json("/tamp/status", "tamp.Status", status, now)

    def _event(self, text: str) -> None:
        now = self.clock()
        line = f"[{now:7.1f} s] {text}"
        self.report.events.append(line)
        self.recorder.json("/tamp/events", "tamp.Event", {"time_s": now, "text": text}, now)
        self.on_event(line)

    def _on_stream(self, key: str, payload: bytes, stamp_ns: int) -> None:
        self.recorder.stream(key, payload, stamp_ns)

    def _on_command(self, key: str, request: dict, reply: dict | None, error: str | None, round_trip_s: float) -> None:
        self.recorder.command(key, request, reply, error, round_trip_s)
