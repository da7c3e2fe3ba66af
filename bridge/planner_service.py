"""Planning as a service (spec/zenoh.md `tamp/plan`): any number of workers answer plan
requests, so a fleet shares planners, and `tamp bench --via zenoh` spreads trials over them.

A request is {"scene": <tamp-scene/1 as JSON>, "options": {"planner", "times", "time_limit_s",
"max_actions", "seed"}}; the reply a tamp-plan/1 (a failed one, with the reason, for a bad
request). Besides `tamp/plan`, each worker serves `tamp/plan/<id>` and declares the liveliness
token `tamp/worker/<id>`, so a client can address workers one by one (the spec's extension).
"""

from __future__ import annotations

import json
import logging
import threading
import uuid
from typing import Any

import zenoh

from tamp.errors import TampError
from tamp.plan import PLAN_FORMAT

log = logging.getLogger("tamp.planner_service")
PLAN_KEY = "tamp/plan"
WORKER_TOKENS = "tamp/worker"


def plan_request(payload: bytes, worker_id: str = "") -> str:
    """Answer one request: the plan JSON, or a failed plan naming what was wrong."""
    from tamp.planner import PlanOptions, plan_scene
    from tamp.world import scene_from_dict

    try:
        data = json.loads(payload)
        scene = scene_from_dict(data["scene"], "<tamp/plan request>")
        o = data.get("options", {})
        options = PlanOptions(o.get("planner", "proposed"), o.get("times", "fixed"), float(o.get("time_limit_s", 60.0)), int(o.get("max_actions", 20)), int(o.get("seed", 0)))
        timer = None
        if options.times == "motion":
            from motion.timing import MotionTimes
            from tamp.problem import build_problem

            timer = MotionTimes.from_spec(scene.robot, build_problem(scene).robot_poses.poses, scene.workspace, options.seed)
        plan = plan_scene(scene, options, timer=timer)
        d = plan.to_dict()
        d["stats"]["worker"] = worker_id
        return json.dumps(d, indent=2)
    except (TampError, KeyError, TypeError, ValueError) as exc:
        log.warning("bad plan request: %s", exc)
        return json.dumps({"format": PLAN_FORMAT, "success": False, "reason": f"bad request: {type(exc).__name__}: {exc}", "stats": {"worker": worker_id}})


class PlannerWorker:
    """Serves plan requests until closed; one plan at a time per worker."""

    def __init__(self, session: zenoh.Session) -> None:
        self.id = uuid.uuid4().hex[:8]
        self._lock = threading.Lock()
        self.served = 0
        self._queryables = [session.declare_queryable(PLAN_KEY, self._serve), session.declare_queryable(f"{PLAN_KEY}/{self.id}", self._serve)]
        self._token = session.liveliness().declare_token(f"{WORKER_TOKENS}/{self.id}")

    def _serve(self, query: zenoh.Query) -> None:
        payload = bytes(query.payload.to_bytes()) if query.payload is not None else b""
        with self._lock:
            text = plan_request(payload, self.id)
            self.served += 1
        query.reply(query.key_expr, text.encode())

    def close(self) -> None:
        self._token.undeclare()
        for q in self._queryables:
            q.undeclare()


def workers(session: zenoh.Session, timeout_s: float = 2.0) -> list[str]:
    """The ids of the workers alive now."""
    ids = [str(r.ok.key_expr).rsplit("/", 1)[1] for r in session.liveliness().get(f"{WORKER_TOKENS}/*", timeout=timeout_s) if r.ok is not None]
    return sorted(set(ids))


def remote_plan(session: zenoh.Session, scene_data: dict[str, Any], options: dict[str, Any], worker: str | None = None, timeout_s: float = 600.0) -> dict[str, Any]:
    """Ask a worker (any, or the named one) for a plan; TampError when none answers."""
    key = PLAN_KEY if worker is None else f"{PLAN_KEY}/{worker}"
    for reply in session.get(key, payload=json.dumps({"scene": scene_data, "options": options}).encode(), timeout=timeout_s):
        if reply.ok is not None:
            return json.loads(reply.ok.payload.to_bytes())
    raise TampError(f"{key}: no planner worker answered within {timeout_s:.0f} s")
