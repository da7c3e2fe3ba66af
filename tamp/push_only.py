"""Objects only pushes move, and the possible target poses every way of pushing them leaves hidden.

A large object the fingers cannot close on moves only by pushes, and a push's end poses are the
arm's (its arcs and their farthest angle), whatever else stands in the shelf. Where it stands,
some possible target poses are hidden even with every other object out of the shelf (`hidden`).
So along any sequence of its poses v0, v1, ..., vk, which is all a plan can do with it, a pose
hidden at every one of them is never revealed. When every such sequence from where it stands
keeps some still-hidden pose hidden, no plan from that state reveals all of HT: the search's
heuristic says so (infinite), and at the start the fewest poses some sequence leaves hidden are
given up so that the search plans for the rest. The sequences are those of the push graph built
with the shelf otherwise empty and hidden only the cells no plan reveals and those of the poses
hidden all along the sequence so far: every push the search can make is one of its edges.
"""

from __future__ import annotations

from collections.abc import Callable

from tamp.geometry import Pose2

Moves = Callable[[Pose2, int], "tuple[Pose2, ...] | None"]
"""The end poses of the object's pushes from a pose (every robot pose) with these HT poses (bits)
still hidden, None where it can be grasped (and then put anywhere)."""
Hidden = Callable[[Pose2], int]
"""The HT poses (bits) no robot pose reveals with only the object, at a pose, in the shelf."""


def pushes_clear(start: Pose2, hidden_now: int, moves: Moves, hidden: Hidden) -> bool:
    """Whether some sequence of pushes from `start` leaves none of `hidden_now` hidden at every pose
    along it (`hidden_now`: the still-possible poses hidden where the object stands)."""
    return least_left(start, hidden_now, moves, hidden) == 0


def least_left(start: Pose2, hidden_now: int, moves: Moves, hidden: Hidden) -> int:
    """Of the poses `hidden_now`, the fewest some sequence of pushes from `start` keeps hidden at
    every pose along it (bits; a sequence may stop anywhere, the start included). A pose where the
    object can be grasped frees it: nothing is left."""
    best = hidden_now
    stack = [(start, hidden_now)]
    seen = {(start, hidden_now)}
    while stack:
        pose, left = stack.pop()
        if left.bit_count() < best.bit_count():
            best = left
        if left == 0:
            return 0
        # the poses left have been hidden all along: their cells are in the way of every push
        ends = moves(pose, left)
        if ends is None:
            return 0
        for end in ends:
            state = (end, left & hidden(end))
            if state not in seen:
                seen.add(state)
                stack.append(state)
    return best
