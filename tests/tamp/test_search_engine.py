"""The generic A* engine on a tiny graph with a known answer, its callback and its limits."""

from __future__ import annotations

from dataclasses import dataclass

from tamp.search import Edge, Limits, astar

# A small weighted graph: the cheapest path s -> a -> c -> g costs 1 + 1 + 1 = 3; s -> b -> g costs 4.
GRAPH = {"s": [("a", 1.0), ("b", 2.0)], "a": [("c", 1.0)], "b": [("g", 2.0)], "c": [("g", 1.0)], "g": []}


@dataclass
class Graph:
    lazy_extra: float = 0.0
    """Added to every edge's cost when refined: the lower bound given first is the graph's cost."""

    def start(self):
        return "s"

    def is_goal(self, state):
        return state == "g"

    def successors(self, state, g, elapsed_s):
        for child, cost in GRAPH[state]:
            yield Edge(f"{state}->{child}", child, cost, cost, exact=self.lazy_extra == 0.0)

    def heuristic(self, state, g, elapsed_s):
        return 0.0

    def rank(self, state, g, elapsed_s):
        return g

    def refine(self, parent, edge, g, elapsed_s):
        if edge.child == "c":
            return None  # this edge turns out infeasible
        cost = edge.cost + self.lazy_extra
        return Edge(edge.action, edge.child, cost, cost)


def test_shortest_path_and_callback():
    events = []
    result = astar(Graph(), on_expand=events.append)
    assert result.success and [e.action for e in result.edges] == ["s->a", "a->c", "c->g"]
    assert sum(e.cost for e in result.edges) == 3.0
    expanded = [e for e in events if not e.goal]
    assert [e.expanded for e in expanded] == list(range(1, len(expanded) + 1))
    assert events[0].parent_id == -1 and events[0].action is None
    # The goal is reported last, once, with the action that reached it.
    assert [e.goal for e in events].count(True) == 1 and events[-1].goal and events[-1].action == "c->g"
    # The callback observes, it does not steer.
    assert [e.action for e in astar(Graph()).edges] == [e.action for e in result.edges]


def test_lazy_edges_are_refined_and_infeasible_ones_dropped():
    result = astar(Graph(lazy_extra=0.5))
    # s->a->c is dropped when refined; s->b->g with refined costs 2.5 + 2.5 remains.
    assert result.success and [e.action for e in result.edges] == ["s->b", "b->g"]
    assert sum(e.cost for e in result.edges) == 5.0
    assert result.stats.refined >= 3 and result.stats.dropped == 1


def test_limits_say_which_limit():
    assert "memory guard" in astar(Graph(), Limits(max_generated=0)).reason
    depth = astar(Graph(), Limits(max_depth=1))
    assert not depth.success and "at most 1 actions" in depth.reason
    ticks = iter(range(100))
    slow = astar(Graph(), Limits(time_limit_s=0.5), clock=lambda: float(next(ticks)))
    assert not slow.success and "time limit" in slow.reason


@dataclass
class Progressing(Graph):
    """The graph with a progress measure: c is worth 2, a and b 1; the goal is out of reach."""

    def is_goal(self, state):
        return False

    def progress(self, state):
        return {"c": 2.0, "a": 1.0, "b": 1.0}.get(state, 0.0)


def test_a_failed_search_returns_its_most_progressing_path():
    result = astar(Progressing(), Limits(max_depth=5))
    assert not result.success and "at most 5 actions" in result.reason
    assert [e.action for e in result.partial] == ["s->a", "a->c"]  # c made most progress
    # Among equal progress the cheaper path: with depth 1 only a (g 1) and b (g 2) are reached.
    assert [e.action for e in astar(Progressing(), Limits(max_depth=1)).partial] == ["s->a"]
    # Without a progress measure there is no partial path.
    assert astar(Graph(), Limits(max_depth=1)).partial == []


class DeadEnds(Graph):
    """The heuristic knows b is a dead end (inf): the search never expands it."""

    dead: frozenset = frozenset({"b"})

    def heuristic(self, state, g, elapsed_s):
        return float("inf") if state in self.dead else 0.0


def test_a_node_with_an_infinite_heuristic_is_never_expanded():
    events = []
    result = astar(DeadEnds(lazy_extra=0.5), on_expand=events.append)
    # s->a->c is infeasible and b is dead: nothing else reaches g.
    assert not result.success and "no action sequence" in result.reason
    assert [e.node for e in events] == ["s", "a"]
    dead_start = DeadEnds()
    dead_start.dead = frozenset({"s"})
    result = astar(dead_start, on_expand=events.append)
    assert not result.success and result.stats.expanded == 0


@dataclass
class Lattice:
    """A 10 x 10 grid of unit steps from (0, 0) to (9, 9) with a weak admissible heuristic (half
    the Manhattan distance): every monotone path is optimal at 18, so A* expands much of the grid."""

    def start(self):
        return (0, 0)

    def is_goal(self, state):
        return state == (9, 9)

    def successors(self, state, g, elapsed_s):
        x, y = state
        for nx, ny in ((x + 1, y), (x, y + 1), (x - 1, y), (x, y - 1)):
            if 0 <= nx < 10 and 0 <= ny < 10:
                yield Edge((nx, ny), (nx, ny), 1.0, 1.0)

    def heuristic(self, state, g, elapsed_s):
        return 0.5 * ((9 - state[0]) + (9 - state[1]))

    def rank(self, state, g, elapsed_s):
        return g

    def refine(self, parent, edge, g, elapsed_s):
        return edge


def test_weighted_astar_finds_a_plan_within_its_bound_after_fewer_expansions():
    optimal = astar(Lattice())
    weighted = astar(Lattice(), weight=2.0)
    assert optimal.success and weighted.success and weighted.weight == 2.0
    cost = sum(e.cost for e in weighted.edges)
    assert sum(e.cost for e in optimal.edges) == 18.0 and 18.0 <= cost <= 2.0 * 18.0
    # Twice half the Manhattan distance is the exact distance: the weighted search walks one path.
    assert weighted.stats.expanded == 18 < optimal.stats.expanded


def test_the_fallback_search_answers_when_astar_reaches_its_share_of_the_budget():
    from tamp.planner import search_in_time

    need = astar(Lattice()).stats.expanded
    budget = Limits(max_expansions=need)  # A* gets half of it and stops; weighted A* needs 18 of the rest
    alone = search_in_time(Lattice(), budget, None)
    assert alone.success and alone.weight == 1.0
    both = search_in_time(Lattice(), budget, 2.0)
    assert both.success and both.weight == 2.0 and sum(e.cost for e in both.edges) == 18.0
    assert both.stats.expanded == need // 2 + 18
    # A* that finishes in its share answers alone
    roomy = search_in_time(Lattice(), Limits(max_expansions=2 * need), 2.0)
    assert roomy.weight == 1.0 and roomy.stats.expanded == need
