"""What a run reports when it ends: whether the target is held, when it was found and grasped
(robot time), the planning calls and deviations, and every event the runtime logged."""

from __future__ import annotations

from dataclasses import dataclass, field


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
