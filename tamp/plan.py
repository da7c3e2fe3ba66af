"""Plans and their JSON form (`tamp-plan/1`, spec/cli.md)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

PLAN_FORMAT = "tamp-plan/1"


@dataclass(frozen=True)
class PlannedAction:
    """One step of a plan as the spec's JSON shows it."""

    type: str
    robot_pose: int
    time_s: float
    revealed: float = 0.0
    """Fraction of the initial possible target poses this action reveals."""
    cumulative_time_s: float = 0.0
    object: str | None = None
    from_pose: tuple[float, float, float] | None = None
    to_pose: tuple[float, float, float] | None = None
    direction: str | None = None
    motions: tuple[tuple[str, float], ...] = ()
    """Named motions and their durations, s (motion-planned times only)."""

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PlannedAction:
        """The inverse of `to_dict` (floats as the JSON rounds them)."""
        return cls(
            d["type"],
            d["robot_pose"],
            d["time_s"],
            d.get("revealed", 0.0),
            d.get("cumulative_time_s", 0.0),
            d.get("object"),
            tuple(d["from"]) if "from" in d else None,
            tuple(d["to"]) if "to" in d else None,
            d.get("direction"),
            tuple((m["name"], m["time_s"]) for m in d.get("motions", ())),
        )

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"type": self.type, "robot_pose": self.robot_pose}
        if self.object is not None:
            d["object"] = self.object
        if self.from_pose is not None:
            d["from"] = [_r(v) for v in self.from_pose]
        if self.to_pose is not None:
            d["to"] = [_r(v) for v in self.to_pose]
        if self.direction is not None:
            d["direction"] = self.direction
        d["time_s"] = _r(self.time_s)
        d["revealed"] = _r(self.revealed)
        d["cumulative_time_s"] = _r(self.cumulative_time_s)
        if self.motions:
            d["motions"] = [{"name": n, "time_s": _r(t)} for n, t in self.motions]
        return d


@dataclass(frozen=True)
class PlanStep:
    """What an executive needs of one planned action: where the robot stands, the action, the
    objects (shape, pose) before it in the plan's order (a grasp plan's end with the target),
    and the upright boxes (shape, pose) over the still-possible target poses the arm must keep
    out of."""

    robot_pose: int
    action: Any
    objects: tuple
    hidden: tuple = ()


@dataclass(frozen=True)
class Plan:
    scene: str
    planner: str
    times: str
    seed: int
    success: bool
    reason: str | None
    expected_time_s: float | None
    actions: tuple[PlannedAction, ...]
    found: dict[str, Any] | None = None
    grasp: dict[str, Any] | None = None
    stats: dict[str, Any] = field(default_factory=dict)
    steps: tuple[PlanStep, ...] = field(default=(), compare=False, repr=False)
    """Each search action as an executive needs it; not serialised."""
    grasp_steps: tuple[PlanStep, ...] = field(default=(), compare=False, repr=False)
    """The same for the grasp plan's actions (objects end with the target)."""
    partial: tuple[PlannedAction, ...] = ()
    """When no plan reveals all of HT: the search's most revealing path (`steps` holds its
    steps), so an executive can act, look and re-plan rather than stop."""

    @property
    def partial_revealed(self) -> float:
        return sum(a.revealed for a in self.partial)

    def to_dict(self, timing: bool = True) -> dict[str, Any]:
        stats = {
            k: (_r(v) if isinstance(v, float) else v) for k, v in self.stats.items() if timing or k != "planning_time_s"
        }
        d: dict[str, Any] = {
            "format": PLAN_FORMAT,
            "scene": self.scene,
            "planner": self.planner,
            "times": self.times,
            "seed": self.seed,
            "success": self.success,
            "reason": self.reason,
            "search": {
                "expected_time_s": None if self.expected_time_s is None else _r(self.expected_time_s),
                "actions": [a.to_dict() for a in self.actions],
            },
        }
        if self.partial:
            # Summed as rounded, so a plan read back from its JSON writes the same bytes.
            d["search"]["best_partial"] = {
                "revealed": _r(sum(_r(a.revealed) for a in self.partial)),
                "actions": [a.to_dict() for a in self.partial],
            }
        if self.found is not None:
            d["found"] = self.found
        if self.grasp is not None:
            d["grasp"] = self.grasp
        d["stats"] = stats
        return d

    def to_json(self, timing: bool = True) -> str:
        """Stable bytes: fixed key order, floats rounded to 6 decimals; `timing=False` drops wall-clock time."""
        return json.dumps(self.to_dict(timing), indent=2) + "\n"

    @classmethod
    def from_dict(cls, d: dict[str, Any], steps: tuple = (), grasp_steps: tuple = ()) -> Plan:
        """The inverse of `to_dict`: `from_dict(p.to_dict()).to_json() == p.to_json()`; the
        executive's steps are not in the JSON and come separately."""
        search = d["search"]
        partial = search.get("best_partial")
        return cls(
            d["scene"],
            d["planner"],
            d["times"],
            d["seed"],
            d["success"],
            d["reason"],
            search["expected_time_s"],
            tuple(PlannedAction.from_dict(a) for a in search["actions"]),
            d.get("found"),
            d.get("grasp"),
            d.get("stats", {}),
            steps,
            grasp_steps,
            tuple(PlannedAction.from_dict(a) for a in partial["actions"]) if partial else (),
        )


def expected_time_s(actions: tuple[PlannedAction, ...]) -> float:
    """Sum over actions of revealed fraction x cumulative time (4.8-4.9)."""
    return sum(a.revealed * a.cumulative_time_s for a in actions)


def _r(v: float) -> float:
    return round(float(v), 6) + 0.0
