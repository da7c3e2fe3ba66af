"""A bounded cache: the memory guard shared by every per-question cache of the planner."""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Hashable
from typing import TypeVar

V = TypeVar("V")


class BoundedCache(OrderedDict):
    """A dict that forgets its oldest entries beyond `max_entries`.

    Values may be None (an infeasible answer is an answer), so test membership with `in`.
    """

    def __init__(self, max_entries: int) -> None:
        super().__init__()
        self.max_entries = max_entries

    def put(self, key: Hashable, value: V) -> V:
        self[key] = value
        if len(self) > self.max_entries:
            self.popitem(last=False)
        return value
