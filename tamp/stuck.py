"""Objects no plan can move, and the possible target poses only they hide.

An object is stuck when no robot pose can grasp or push it even with every other object out of
the shelf (but the stuck ones) and every possible target pose revealed that any view could reveal
while it stands where it is. That is the most room the search can ever give it: an approach is
only ever blocked by more objects and more hidden cells, and a view only reveals less with more
objects in the shelf. So a stuck object stays at its start pose in every state the search reaches,
and a possible target pose no robot pose reveals with only the stuck objects in the shelf is never
revealed: no plan reveals all of HT. The search then settles those poses from its start (they stay
obstacles for the arm) and finds the best plan for the rest, what an executive can still do,
instead of exhausting every arrangement before it gives up.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tamp.actions import MANIPULABLE
from tamp.geometry import Pose2

if TYPE_CHECKING:  # the search builds its own and hands itself over
    from tamp.search_planner import ObjectSearch


@dataclass(frozen=True)
class NeverRevealed:
    """What no plan reveals, and why."""

    bits: int = 0
    """The HT poses (a bitset over HT) no sequence of actions reveals."""
    stuck: tuple[int, ...] = ()
    """Indices of the objects no robot pose can grasp or push, in scene order."""


def never_revealed(search: ObjectSearch, poses: tuple[Pose2, ...]) -> NeverRevealed:
    """The stuck objects among those at `poses` (the start), found to a fixed point (a stuck object
    is an obstacle to the others' approaches), and the HT poses only they hide."""
    stuck: set[int] = set()
    changed = True
    while changed:
        changed = False
        for j in range(len(poses)):
            if j not in stuck and not _movable(search, poses, j, stuck):
                stuck.add(j)
                changed = True
    if not stuck:
        return NeverRevealed()
    return NeverRevealed(search.all_bits & ~_revealable(search, poses, stuck), tuple(sorted(stuck)))


def _revealable(search: ObjectSearch, poses: tuple[Pose2, ...], present: Iterable[int]) -> int:
    """The HT poses some robot pose reveals with only the objects `present` in the shelf."""
    keep = set(present)
    arrangement = tuple(p if k in keep else None for k, p in enumerate(poses))
    bits = 0
    for r in range(search.n_poses):
        bits |= search.revealed_with(r, arrangement)
    return bits


def _movable(search: ObjectSearch, poses: tuple[Pose2, ...], j: int, stuck: set[int]) -> bool:
    """Whether some robot pose could grasp or push object j with only the stuck objects beside it
    and only the poses they and j hide still possible (placements not asked: any would do)."""
    hidden = search.hidden_cells(_revealable(search, poses, stuck | {j}))
    others = [(search.shapes[k], poses[k]) for k in sorted(stuck)]
    shape, pose = search.shapes[j], poses[j]
    large = search.arm.is_large(shape)
    for r, robot in enumerate(search.problem.robot_poses.poses):
        if search.reach.access(r, shape, pose, others, hidden) != MANIPULABLE:
            continue
        if search.arm.grasp(robot, shape, pose) is not None and (
            not large or search.reach.access(r, shape, pose, others, hidden, True) == MANIPULABLE
        ):
            return True
        if large:
            alone = [j, *sorted(stuck)]
            if search.moves.pushes(r, [search.shapes[k] for k in alone], [poses[k] for k in alone], 0, hidden):
                return True
    return False


def describe(never: NeverRevealed, n_ht: int, names: list[str]) -> str:
    """One line: how many poses no plan reveals, and which objects nothing can move."""
    stuck = ", ".join(names[k] for k in never.stuck)
    return (
        f"{never.bits.bit_count()} of the {n_ht} possible target poses can never be revealed: "
        f"{stuck} can be neither grasped nor pushed from any robot pose"
    )
