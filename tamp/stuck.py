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

import numpy as np

from tamp.actions import MANIPULABLE
from tamp.blockers import blocker_table, self_blocking
from tamp.geometry import Pose2, Shape
from tamp.push_only import least_left

if TYPE_CHECKING:  # the search builds its own and hands itself over
    from tamp.search_planner import ObjectSearch


@dataclass(frozen=True)
class NeverRevealed:
    """What no plan reveals, and why."""

    bits: int = 0
    """The HT poses (a bitset over HT) no sequence of actions reveals."""
    stuck: tuple[int, ...] = ()
    """Indices of the objects no robot pose can grasp or push, in scene order."""
    pushed_only: tuple[int, ...] = ()
    """Objects only pushes move, every sequence of which keeps some poses hidden: of those, the
    fewest some sequence leaves are in `bits` (given up; another plan may give up others)."""


def never_revealed(search: ObjectSearch, poses: tuple[Pose2, ...]) -> NeverRevealed:
    """The stuck objects among those at `poses` (the start), found to a fixed point (a stuck object
    is an obstacle to the others' approaches), and the HT poses only they hide, or that no robot
    pose sees even with the shelf empty. The fixed point starts from the objects that stand in
    each other's way from every robot pose (`tamp.blockers.self_blocking`), which no relaxation
    of one object at a time finds."""
    none_hidden = np.zeros(search.problem.scene.workspace.shape[:2], dtype=bool)
    blockers = blocker_table(search.reach, search.n_poses, search.shapes, poses, none_hidden)
    mutual = self_blocking(blockers)
    stuck: set[int] = {j for j in range(len(poses)) if mutual >> j & 1}
    changed = True
    while changed:
        changed = False
        for j in range(len(poses)):
            if j not in stuck and not _movable(search, poses, j, stuck):
                stuck.add(j)
                changed = True
    bits = search.all_bits & ~revealable(search, poses, stuck)
    pushed_only = []
    for j, shape in enumerate(search.shapes):
        if j in stuck or not search.arm.is_large(shape):
            continue
        left = least_left(
            poses[j],
            ~bits & search.all_bits & search.ways.hidden_alone(j, poses[j]),
            lambda pose, hidden, j=j: search.ways.push_moves(j, pose, hidden),
            lambda pose, j=j: search.ways.hidden_alone(j, pose),
        )
        if left:
            bits |= left
            pushed_only.append(j)
    return NeverRevealed(bits, tuple(sorted(stuck)), tuple(pushed_only))


def revealable(search: ObjectSearch, poses: tuple[Pose2, ...], present: Iterable[int]) -> int:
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
    hidden = search.hidden_cells(revealable(search, poses, stuck | {j}))
    return movable_among(search, j, poses[j], [(search.shapes[k], poses[k]) for k in sorted(stuck)], hidden)


def movable_among(
    search: ObjectSearch, j: int, pose: Pose2, others: list[tuple[Shape, Pose2]], hidden_cells: np.ndarray
) -> bool:
    """Whether some robot pose could grasp or push object j at `pose` among `others` and hidden cells."""
    return any(movable_from(search, r, search.shapes[j], pose, others, hidden_cells) for r in range(search.n_poses))


def movable_from(
    search: ObjectSearch,
    robot_pose: int,
    shape: Shape,
    pose: Pose2,
    others: list[tuple[Shape, Pose2]],
    hidden_cells: np.ndarray,
) -> bool:
    """Whether the object at `pose` can be grasped or pushed from a robot pose among `others` and
    hidden cells (where it would be put is not asked: any placement would do)."""
    if search.reach.access(robot_pose, shape, pose, others, hidden_cells) != MANIPULABLE:
        return False
    if graspable_from(search, robot_pose, shape, pose, others, hidden_cells):
        return True
    return search.arm.is_large(shape) and bool(
        search.moves.pushes(
            robot_pose, [shape, *(s for s, _ in others)], [pose, *(p for _, p in others)], 0, hidden_cells
        )
    )


def graspable_from(
    search: ObjectSearch,
    robot_pose: int,
    shape: Shape,
    pose: Pose2,
    others: list[tuple[Shape, Pose2]],
    hidden_cells: np.ndarray,
) -> bool:
    """Whether the fingers close on the object at `pose` from a robot pose: a grasp fits, and for a
    large object the fingers' way in past its near side is clear too (the push's is asked apart)."""
    if search.grasp_at_rest(robot_pose, shape, pose) is None:
        return False
    return (
        not search.arm.is_large(shape)
        or search.reach.access(robot_pose, shape, pose, others, hidden_cells, True) == MANIPULABLE
    )


def describe(never: NeverRevealed, n_ht: int, names: list[str]) -> str:
    """One line: how many poses no plan reveals, and which objects nothing can move."""
    head = f"{never.bits.bit_count()} of the {n_ht} possible target poses can never be revealed: "
    why = []
    if never.stuck:
        stuck = ", ".join(names[k] for k in never.stuck)
        rest = "even with every object but these out of the way"
        why.append(f"{stuck} can be neither grasped nor pushed from any robot pose, {rest}")
    if never.pushed_only:
        pushed = ", ".join(names[k] for k in never.pushed_only)
        why.append(f"{pushed} can only be pushed, and every way of pushing keeps some hidden (the fewest are given up)")
    return head + ("; ".join(why) if why else "no robot pose sees them even with the shelf empty")
