"""Baselines of thesis 5.2: the greedy planner (utility 5.1). Exhaustive A* is `ObjectSearch`
with sampling off (see `tamp.planner`)."""

from __future__ import annotations

import time

import numpy as np

from tamp.actions import GraspPlace
from tamp.search import Edge, Limits, SearchResult, SearchStats
from tamp.search_planner import ObjectSearch


def greedy(search: ObjectSearch, rng: np.random.Generator, limits: Limits = Limits()) -> SearchResult:
    """Take, at each step, the action of highest utility Δn / T_A; grasped objects go to the largest x.

    When no action reveals anything the planner has no preference and takes a random one
    (seeded), as the thesis's greedy planner does; it fails past `limits.max_depth` actions.
    """
    t0 = time.perf_counter()
    stats = SearchStats(generated=1)
    node = search.start()
    edges: list[Edge] = []
    while not search.is_goal(node):
        if len(edges) >= limits.max_depth:
            return _fail(edges, stats, t0, f"more than {limits.max_depth} actions")
        if time.perf_counter() - t0 > limits.time_limit_s:
            return _fail(edges, stats, t0, f"time limit of {limits.time_limit_s:g} s reached")
        stats.expanded += 1
        elapsed = sum(e.time_s for e in edges)
        candidates = _deepest_placements(list(search.successors(node, 0.0, elapsed)))
        # The greedy utility needs real times: refine lower bounds (motion-planned timers).
        candidates = [e if e.exact else search.refine(node, e, 0.0, elapsed) for e in candidates]
        candidates = [e for e in candidates if e is not None]
        stats.generated += len(candidates)
        if not candidates:
            return _fail(edges, stats, t0, "no feasible action")
        utilities = [e.revealed / e.time_s for e in candidates]
        best = max(utilities)
        if best > 0:
            edge = candidates[utilities.index(best)]
        else:
            edge = candidates[int(rng.integers(len(candidates)))]
        edges.append(edge)
        node = edge.child
    stats.planning_time_s = time.perf_counter() - t0
    return SearchResult(edges, True, None, stats, node)


def _deepest_placements(edges: list[Edge]) -> list[Edge]:
    """Keep, per grasped object, only the placement with the largest x (then the smallest y)."""
    best: dict[int, Edge] = {}
    out: list[Edge] = []
    for e in edges:
        a = e.action
        if isinstance(a, GraspPlace):
            cur = best.get(a.obj)
            if cur is None or (a.place.x_m, -a.place.y_m) > (cur.action.place.x_m, -cur.action.place.y_m):
                best[a.obj] = e
        else:
            out.append(e)
    return out + [best[k] for k in sorted(best)]


def _fail(edges: list[Edge], stats: SearchStats, t0: float, reason: str) -> SearchResult:
    stats.planning_time_s = time.perf_counter() - t0
    return SearchResult(edges, False, reason, stats)
