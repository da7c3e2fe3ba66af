"""Planning as a service (spec/zenoh.md `tamp/plan`): any number of workers answer plan
requests, so a fleet shares planners, and `tamp bench --via zenoh` spreads trials over them.

A request is {"scene": <tamp-scene/1 as JSON>, "options": {"planner", "times", "time_limit_s",
"max_actions", "seed", "max_expansions", "view_while_holding"}}; the reply a tamp-plan/1 (a failed
one, with the reason, for a bad request). Besides `tamp/plan`, each worker serves `tamp/plan/<id>`
and declares the liveliness token `tamp/worker/<id>`, so a client can address workers one by one
(the spec's extension).

A runtime planning mid-run adds "view": {"robot_poses": [[x, y, yaw_deg], ...], "start",
"seen_empty": {"shape", "bits" (base64 of the packed bools)}, "grasping", "banned"} and gets
the same plan as `planning_call.plan_view` would make locally, plus "steps": the executive's
(robot pose, action, objects) of each step, exact (an extension of tamp-plan/1).
"""

from __future__ import annotations

import base64
import json
import logging
import threading
import uuid
from typing import Any

import numpy as np
import zenoh

from tamp.errors import TampError
from tamp.heap import settled_heap
from tamp.plan import PLAN_FORMAT

log = logging.getLogger("tamp.planner_service")
PLAN_KEY = "tamp/plan"
_PLAN_FIELDS = (
    "planner",
    "times",
    "time_limit_s",
    "max_actions",
    "seed",
    "placement_step_m",
    "max_expansions",
    "view_while_holding",
)
WORKER_TOKENS = "tamp/worker"


def plan_request(payload: bytes, worker_id: str = "") -> str:
    """Answer one request: the plan JSON, or a failed plan naming what was wrong."""
    from tamp.planner import plan_scene
    from tamp.world import scene_from_dict

    try:
        data = json.loads(payload)
        if "view" in data:
            return _view_request(data, worker_id)
        scene = scene_from_dict(data["scene"], "<tamp/plan request>")
        options = request_options(data.get("options", {}))
        timer = None
        if options.times == "motion":
            from motion.timing import MotionTimes
            from tamp.problem import build_problem

            timer = MotionTimes.from_spec(
                scene.robot, build_problem(scene).robot_poses.poses, scene.workspace, options.seed
            )
        with settled_heap():
            plan = plan_scene(scene, options, timer=timer)
        d = plan.to_dict()
        d["stats"]["worker"] = worker_id
        return json.dumps(d, indent=2)
    except (TampError, KeyError, TypeError, ValueError, RecursionError) as exc:
        log.warning("bad plan request: %s", exc)
        return json.dumps(
            {
                "format": PLAN_FORMAT,
                "success": False,
                "reason": f"bad request: {type(exc).__name__}: {exc}",
                "stats": {"worker": worker_id},
            }
        )


def request_options(o: dict):
    """A request's options over the runtime's planning defaults (fixed times, 60 s per call), but
    for the thesis's grasp-and-place, as `tamp plan` and `tamp bench` have it (a scene request
    plans a scene; a runtime's view request sends all of its options)."""
    from bridge.planning_call import RuntimeOptions
    from tamp.planner import PlanOptions

    casts = {
        "time_limit_s": float,
        "max_actions": int,
        "seed": int,
        "placement_step_m": float,
        "view_while_holding": bool,
    }
    plan = {k: (casts[k](v) if k in casts else v) for k, v in o.items() if k in _PLAN_FIELDS}
    return RuntimeOptions().replace(**{"view_while_holding": PlanOptions.view_while_holding, **plan}).plan


def view_from_request(data: dict, source: str = "<tamp/plan request>") -> tuple:
    """The arguments of `planning_call.plan_view` from a view request (the inverse of `view_request`)."""
    from bridge.failure_memory import bans_from_json
    from bridge.planning_call import RuntimeOptions
    from tamp.geometry import Pose2
    from tamp.world import RobotPoses, Workspace, scene_from_dict

    scene = scene_from_dict(data["scene"], source)
    v = data["view"]
    poses = RobotPoses(tuple(Pose2(*p) for p in v["robot_poses"]), int(v["start"]))
    seen = unpack_bools(v["seen_empty"])
    ws = data["workspace"]
    workspace = Workspace(tuple(ws["min"]), tuple(ws["max"]), ws["voxel"])
    return (
        scene,
        poses,
        seen,
        bool(v["grasping"]),
        bans_from_json(v["banned"]),
        RuntimeOptions.from_dict(data["options"]),
        workspace,
    )


def _view_request(data: dict, worker_id: str) -> str:
    from bridge.planning_call import plan_view

    _, plan = plan_view(*view_from_request(data))
    v = data["view"]
    d = plan.to_dict(timing=False)
    d["stats"]["worker"] = worker_id
    d["steps"] = [step_to_dict(s) for s in (plan.grasp_steps if v["grasping"] else plan.steps)]
    return json.dumps(d)


def view_request(scene, poses, seen: np.ndarray, grasping: bool, banned: set, options, workspace) -> dict[str, Any]:
    """What `planning_call.plan_view` takes, as a request."""
    from bridge.failure_memory import bans_to_json
    from tamp.world import scene_to_dict

    return {
        "scene": scene_to_dict(scene),
        "options": options.to_dict(),
        "workspace": {"min": list(workspace.min_m), "max": list(workspace.max_m), "voxel": workspace.voxel_m},
        "view": {
            "robot_poses": [[p.x_m, p.y_m, p.yaw_deg] for p in poses.poses],
            "start": poses.start,
            "seen_empty": pack_bools(seen),
            "grasping": grasping,
            "banned": bans_to_json(banned),
        },
    }


def plan_view_remotely(session: zenoh.Session, scene, poses, seen, grasping: bool, banned, options, workspace):
    """`planning_call.plan_view` made by any worker on tamp/plan: (the plan, the worker's id)."""
    req = view_request(scene, poses, seen, grasping, banned, options, workspace)
    reply = remote_plan(
        session, req.pop("scene"), req.pop("options"), timeout_s=2 * options.plan.time_limit_s + 30.0, extra=req
    )
    return plan_from_reply(reply, scene, grasping), reply.get("stats", {}).get("worker", "?")


def plan_from_reply(reply: dict[str, Any], scene, grasping: bool):
    """A worker's reply to a view request as the Plan the runtime executes."""
    from tamp.plan import Plan

    if "search" not in reply:
        raise TampError(f"planner worker {reply.get('stats', {}).get('worker', '?')}: {reply.get('reason')}")
    shapes = [o.shape for o in scene.objects] + [scene.target.shape]
    steps = tuple(step_from_dict(s, shapes) for s in reply.get("steps", []))
    reply = {
        **reply,
        "stats": {k: v for k, v in reply["stats"].items() if k != "worker"},
    }  # the plan as a local one would be
    return Plan.from_dict(reply, steps=() if grasping else steps, grasp_steps=steps if grasping else ())


def step_to_dict(step) -> dict[str, Any]:
    """A `PlanStep` as the view reply's JSON carries it."""
    from tamp.actions import action_to_dict

    return {
        "robot_pose": step.robot_pose,
        "action": action_to_dict(step.action),
        "objects": [[p.x_m, p.y_m, p.yaw_deg] for _, p in step.objects],
        "hidden": [[p.x_m, p.y_m, *box.size_m] for box, p in step.hidden],
    }


def step_from_dict(d: dict[str, Any], shapes: list):
    from tamp.actions import action_from_dict
    from tamp.geometry import Box, Pose2
    from tamp.plan import PlanStep

    hidden = tuple((Box((dx, dy, h)), Pose2(x, y, 0.0)) for x, y, dx, dy, h in d.get("hidden", []))
    return PlanStep(
        d["robot_pose"],
        action_from_dict(d["action"]),
        tuple((shapes[k], Pose2(*p)) for k, p in enumerate(d["objects"])),
        hidden,
    )


def pack_bools(a: np.ndarray) -> dict[str, Any]:
    return {"shape": list(a.shape), "bits": base64.b64encode(np.packbits(a.ravel()).tobytes()).decode()}


def unpack_bools(d: dict[str, Any]) -> np.ndarray:
    n = int(np.prod(d["shape"]))
    return (
        np.unpackbits(np.frombuffer(base64.b64decode(d["bits"]), dtype=np.uint8))[:n].astype(bool).reshape(d["shape"])
    )


class PlannerWorker:
    """Serves plan requests until closed; one plan at a time per worker."""

    def __init__(self, session: zenoh.Session) -> None:
        self.id = uuid.uuid4().hex[:8]
        self._lock = threading.Lock()
        self.served = 0
        self._queryables = [
            session.declare_queryable(PLAN_KEY, self._serve),
            session.declare_queryable(f"{PLAN_KEY}/{self.id}", self._serve),
        ]
        self._token = session.liveliness().declare_token(f"{WORKER_TOKENS}/{self.id}")

    def _serve(self, query: zenoh.Query) -> None:
        payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""
        with self._lock:
            try:
                text = plan_request(payload, self.id)
            except Exception as exc:  # a fault of the planner itself: answered, and the worker serves on
                log.exception("plan request failed")
                text = json.dumps(
                    {
                        "format": PLAN_FORMAT,
                        "success": False,
                        "reason": f"planner fault: {type(exc).__name__}: {exc}",
                        "stats": {"worker": self.id},
                    }
                )
            self.served += 1
        query.reply(query.key_expr, text.encode())

    def close(self) -> None:
        self._token.undeclare()
        for q in self._queryables:
            q.undeclare()


def workers(session: zenoh.Session, timeout_s: float = 2.0) -> list[str]:
    """The ids of the workers alive now."""
    ids = [
        str(r.ok.key_expr).rsplit("/", 1)[1]
        for r in session.liveliness().get(f"{WORKER_TOKENS}/*", timeout=timeout_s)
        if r.ok is not None
    ]
    return sorted(set(ids))


def remote_plan(
    session: zenoh.Session,
    scene_data: dict[str, Any],
    options: dict[str, Any],
    worker: str | None = None,
    timeout_s: float = 600.0,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Ask a worker (any, or the named one) for a plan; TampError when none answers."""
    key = PLAN_KEY if worker is None else f"{PLAN_KEY}/{worker}"
    request = {"scene": scene_data, "options": options, **(extra or {})}
    for reply in session.get(key, payload=json.dumps(request).encode(), timeout=timeout_s):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    raise TampError(f"{key}: no planner worker answered within {timeout_s:.0f} s")
