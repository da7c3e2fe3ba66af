"""A generic best-first / A* engine: open list, exact duplicate detection, statistics, limits.

Costs here may depend on the elapsed time along the path (thesis 4.8), so the problem gives
two numbers per path: `h` (the estimate of the rest) and `rank` (what orders paths that reach
the same state; DESIGN.md: g + r * T). A state is closed the first time it is popped; a later
path to it is dropped when its rank is not better than the best seen. The engine reports
through an `on_expand` callback and never prints.
"""

from __future__ import annotations

import heapq
import math
import time
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass, field
from typing import Generic, Protocol, TypeVar

S = TypeVar("S", bound=Hashable)


@dataclass(frozen=True)
class Edge(Generic[S]):
    """One successor: the action taken, the state reached, its cost and its duration."""

    action: object
    child: S
    cost: float
    time_s: float
    revealed: int = 0
    """Problem-defined payload carried into the plan (here: poses revealed by the action)."""
    exact: bool = True
    """False when cost and time are lower bounds; the search asks `refine` before expanding it."""


class Problem(Protocol[S]):
    def start(self) -> S: ...
    def is_goal(self, state: S) -> bool: ...
    def successors(self, state: S, g: float, elapsed_s: float) -> Iterable[Edge[S]]: ...
    def heuristic(self, state: S, g: float, elapsed_s: float) -> float: ...
    def rank(self, state: S, g: float, elapsed_s: float) -> float: ...
    def refine(self, parent: S, edge: Edge[S], g: float, elapsed_s: float) -> Edge[S] | None: ...


@dataclass(frozen=True)
class Limits:
    """When the search gives up."""

    time_limit_s: float = 600.0
    """Wall-clock planning time."""
    max_depth: int = 20
    """Most actions in a plan (thesis 5.2)."""
    max_generated: int = 3_000_000
    """Memory guard: most nodes generated."""
    max_expansions: int | None = None
    """Node budget: most nodes expanded; None for no budget. A search that ends within its budget
    and before the wall-clock limit depends on nothing but its inputs (tests and benchmarks use it)."""


@dataclass(frozen=True)
class ExpandEvent:
    """What `on_expand` is told each time a node is expanded."""

    node_id: int
    parent_id: int
    action: object
    g: float
    h: float
    elapsed_s: float
    depth: int
    expanded: int
    generated: int
    planning_time_s: float
    node: object = None
    """The expanded search node itself (its state), for observers such as the rerun viewer."""
    goal: bool = False
    """The node reached the goal: the search ends here (it is reported, not expanded)."""


@dataclass
class SearchStats:
    expanded: int = 0
    generated: int = 0
    refined: int = 0
    """Edges whose lower bound was replaced by the real cost (lazy evaluation)."""
    dropped: int = 0
    """Edges found infeasible when refined."""
    planning_time_s: float = 0.0

    @property
    def branching_factor(self) -> float:
        return self.generated / self.expanded if self.expanded else 0.0


@dataclass
class SearchResult(Generic[S]):
    edges: list[Edge[S]]
    """The actions from the start to the goal; empty when none was found."""
    success: bool
    reason: str | None
    stats: SearchStats = field(default_factory=SearchStats)
    final_state: S | None = None
    limit: str | None = None
    """Which limit ended a failed search: "expansions", "time" or "memory"; None on success and
    when every path of at most `max_depth` actions was searched."""
    weight: float = 1.0
    """The heuristic's weight of the search that answered (`astar`'s `weight`)."""
    partial: list[Edge[S]] = field(default_factory=list)
    """On failure, for a problem with `progress(state)`: the path to the expanded node of most
    progress (least g among equals), an executive's best next steps; empty without progress."""


@dataclass
class _Record:
    state: object
    g: float
    elapsed_s: float
    depth: int
    parent: int
    edge: Edge | None


def astar(
    problem: Problem[S],
    limits: Limits = Limits(),
    on_expand: Callable[[ExpandEvent], None] | None = None,
    clock: Callable[[], float] = time.perf_counter,
    weight: float = 1.0,
) -> SearchResult[S]:
    """Best-first search on f = g + weight * h with duplicate detection by `rank`. Weight 1 is A*;
    above 1 it is weighted A*: with an admissible h its plan costs at most `weight` times the
    optimum, and it is found after far fewer expansions where many plans cost nearly the same."""
    progress = getattr(problem, "progress", None)
    best: tuple[float, float, int] = (0.0, 0.0, 0)  # (progress, -g, record id)

    def failed(reason: str, limit: str | None = None) -> SearchResult[S]:
        partial = _path(records, best[2]) if best[0] > 0 else []
        return SearchResult([], False, reason, stats, partial=partial, limit=limit, weight=weight)

    t0 = clock()
    stats = SearchStats()
    start = problem.start()
    records: list[_Record] = [_Record(start, 0.0, 0.0, 0, -1, None)]
    # Ranks of exact paths only: a lower-bound edge must not prune a path it may turn out worse than.
    best_rank: dict[S, float] = {start: problem.rank(start, 0.0, 0.0)}
    closed: set[S] = set()
    h0 = problem.heuristic(start, 0.0, 0.0)
    # (f, -depth, insertion id): ties go to deeper nodes, then to the first generated. A node
    # whose heuristic is infinite has no way to the goal: it is not queued.
    heap: list[tuple[float, int, int]] = [(weight * h0, 0, 0)] if math.isfinite(h0) else []
    stats.generated = 1
    while heap:
        f, _, rid = heapq.heappop(heap)
        rec = records[rid]
        state = rec.state
        if state in closed:
            continue
        if rec.edge is not None and not rec.edge.exact:
            # Lazy evaluation: the edge is on the best path now; get its real cost.
            parent = records[rec.parent]
            edge = problem.refine(parent.state, rec.edge, parent.g, parent.elapsed_s)
            stats.refined += 1
            if edge is None:
                stats.dropped += 1
                continue
            g, t = parent.g + edge.cost, parent.elapsed_s + edge.time_s
            rank = problem.rank(state, g, t)
            old = best_rank.get(state)
            if old is not None and old <= rank + 1e-12:
                continue
            best_rank[state] = rank
            records.append(_Record(state, g, t, rec.depth, rec.parent, edge))
            h = problem.heuristic(state, g, t)
            if math.isfinite(h):
                heapq.heappush(heap, (g + weight * h, -rec.depth, len(records) - 1))
            continue
        closed.add(state)
        if progress is not None:
            p = progress(state)
            if (p, -rec.g) > best[:2]:
                best = (p, -rec.g, rid)
        if problem.is_goal(state):
            stats.planning_time_s = clock() - t0
            if on_expand is not None:
                on_expand(
                    ExpandEvent(
                        rid,
                        rec.parent,
                        rec.edge.action if rec.edge else None,
                        rec.g,
                        0.0,
                        rec.elapsed_s,
                        rec.depth,
                        stats.expanded,
                        stats.generated,
                        stats.planning_time_s,
                        rec.state,
                        goal=True,
                    )
                )
            return SearchResult(_path(records, rid), True, None, stats, state, weight=weight)
        elapsed = clock() - t0
        if elapsed > limits.time_limit_s:
            stats.planning_time_s = elapsed
            return failed(f"time limit of {limits.time_limit_s:g} s reached", "time")
        if stats.generated > limits.max_generated:
            stats.planning_time_s = elapsed
            return failed(f"memory guard: more than {limits.max_generated} nodes generated", "memory")
        if limits.max_expansions is not None and stats.expanded >= limits.max_expansions:
            stats.planning_time_s = elapsed
            return failed(f"expansion budget of {limits.max_expansions} nodes reached", "expansions")
        stats.expanded += 1
        if on_expand is not None:
            on_expand(
                ExpandEvent(
                    rid,
                    rec.parent,
                    rec.edge.action if rec.edge else None,
                    rec.g,
                    (f - rec.g) / weight,
                    rec.elapsed_s,
                    rec.depth,
                    stats.expanded,
                    stats.generated,
                    elapsed,
                    rec.state,
                )
            )
        if rec.depth >= limits.max_depth:
            continue
        for edge in problem.successors(state, rec.g, rec.elapsed_s):
            child = edge.child
            if child in closed:
                continue
            g = rec.g + edge.cost
            t = rec.elapsed_s + edge.time_s
            rank = problem.rank(child, g, t)
            old = best_rank.get(child)
            if old is not None and old <= rank + 1e-12:
                continue
            if edge.exact:
                best_rank[child] = rank
            records.append(_Record(child, g, t, rec.depth + 1, rid, edge))
            stats.generated += 1
            h = problem.heuristic(child, g, t)
            if math.isfinite(h):
                heapq.heappush(heap, (g + weight * h, -(rec.depth + 1), len(records) - 1))
            elif progress is not None and edge.exact:
                # No way to the goal from here, but its path may still be the most revealing one.
                p = progress(child)
                if (p, -g) > best[:2]:
                    best = (p, -g, len(records) - 1)
    stats.planning_time_s = clock() - t0
    return failed(f"no action sequence of at most {limits.max_depth} actions reaches the goal")


def _path(records: list[_Record], rid: int) -> list[Edge]:
    edges = []
    while records[rid].edge is not None:
        edges.append(records[rid].edge)
        rid = records[rid].parent
    return edges[::-1]
