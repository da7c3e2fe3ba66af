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


class CacheTables:
    """One BoundedCache per key (a shape; a robot pose and a shape), made on first use: the search
    asks about many placements of one object in a row, and a table of its own hashes the placement
    alone, not the shape with it."""

    def __init__(self, entries_each: int) -> None:
        self.entries_each = entries_each
        self._tables: dict[Hashable, BoundedCache] = {}

    def of(self, key: Hashable) -> BoundedCache:
        table = self._tables.get(key)
        if table is None:
            table = self._tables[key] = BoundedCache(self.entries_each)
        return table
