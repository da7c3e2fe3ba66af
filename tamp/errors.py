"""The exception tree: every error the product raises derives from `TampError`.

Each class builds its own message from structured fields, as mcap's `McapError` does.
Only the CLI prints them.
"""

from __future__ import annotations

from pathlib import Path


class TampError(Exception):
    """Base of every error raised by ario-tamp."""


class SceneError(TampError):
    """A scene or robot file broke a rule: names the file, the field and the rule."""

    def __init__(self, file: str | Path, field: str, rule: str) -> None:
        self.file = str(file)
        self.field = field
        self.rule = rule
        super().__init__(f"{self.file}: {field}: {rule}")

    def __reduce__(self):
        # Rebuilt from its fields, so it crosses process boundaries (benchmark workers).
        return (type(self), (self.file, self.field, self.rule))


class NoPlanFound(TampError):
    """The planner ran but found no plan within its limits."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(f"no plan found: {reason}")

    def __reduce__(self):
        return (type(self), (self.reason,))


class MotionError(TampError):
    """The motion layer could not set up or answer a motion question."""


class PerceptionError(TampError):
    """Perception could not turn a point cloud into a world model."""


class DriverError(TampError):
    """A robot driver did not answer, answered with an error, or was lost."""


class LogError(TampError):
    """A recorded log cannot be read or lacks what was asked of it: names the file and what is missing."""

    def __init__(self, file: str | Path, problem: str) -> None:
        self.file, self.problem = str(file), problem
        super().__init__(f"{self.file}: {problem}")

    def __reduce__(self):
        return (type(self), (self.file, self.problem))
