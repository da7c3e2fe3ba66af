"""What the arm can do with each object, the shelf otherwise empty, and what follows for a search
state: the moves an object in the way needs first (`tamp.blockers`), objects that never move
again, and whether some way of pushing a large object reveals what it hides (`tamp.push_only`).

One `ObjectWays` per search, asked by its heuristic and by `tamp.stuck`; every answer is kept
per question.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tamp.actions import MANIPULABLE
from tamp.blockers import blocker_table, prerequisite_moves
from tamp.cache import BoundedCache
from tamp.geometry import Pose2, placement_key
from tamp.push_only import pushes_clear
from tamp.stuck import graspable_from, movable_among, revealable

if TYPE_CHECKING:  # the search builds its own and hands itself over
    from tamp.search_planner import ObjectSearch

_UNSET = object()
"""A cache's "not asked yet" (None is an answer)."""


class ObjectWays:
    """Per object and arrangement, the ways the arm has to it and where its pushes take it."""

    def __init__(self, search: ObjectSearch, cache_entries: int) -> None:
        self.search = search
        self._prerequisites = BoundedCache(cache_entries)
        self._movable = BoundedCache(cache_entries)
        self._push_moves = BoundedCache(cache_entries)
        self._pushes_clear = BoundedCache(cache_entries)

    def prerequisites(self, poses: tuple[Pose2, ...]) -> tuple[tuple[float | None, ...], tuple[float, ...]]:
        """Per object, the least time of the manipulations of others before the arm can reach it
        from any robot pose (`tamp.blockers`; None for an object that never moves), and its own
        least manipulation time, from where it stands."""
        hit = self._prerequisites.get(poses)
        if hit is None:
            sr = self.search
            permanent = sr.hidden_cells(sr.all_bits)
            movable = [self.movable_alone(j, pose) for j, pose in enumerate(poses)]
            blockers = blocker_table(sr.reach, sr.n_poses, sr.shapes, poses, permanent, movable)
            t_min = sr.timer.min_action_s()
            weights = tuple(
                max(t_min, min(sr.timer.manipulation_lower_bound_s(r, s, p) for r in range(sr.n_poses)))
                for s, p in zip(sr.shapes, poses)
            )
            hit = self._prerequisites.put(poses, (prerequisite_moves(blockers, weights), weights))
        return hit

    def movable_alone(self, j: int, pose: Pose2) -> bool:
        """Whether some robot pose grasps or pushes object j at `pose` with the shelf otherwise empty
        and no cell hidden but those no plan reveals: a large object pushed against a board may
        have no push left, and then it never moves again."""
        sr = self.search
        key = (j, placement_key(sr.shapes[j], pose))
        hit = self._movable.get(key)
        if hit is None:
            hit = self._movable.put(key, movable_among(sr, j, pose, [], sr.hidden_cells(sr.all_bits)))
        return hit

    def push_moves(self, j: int, pose: Pose2, hidden_bits: int = 0) -> tuple[Pose2, ...] | None:
        """Where pushes from any robot pose take object j from `pose`, the shelf otherwise empty and
        hidden only the HT poses `hidden_bits` and those no plan reveals; None where it can be
        grasped (`tamp.push_only`)."""
        sr = self.search
        key = (j, placement_key(sr.shapes[j], pose), hidden_bits)
        hit = self._push_moves.get(key, _UNSET)
        if hit is _UNSET:
            hidden = sr.hidden_cells(sr.all_bits & ~hidden_bits)
            shape, ends = sr.shapes[j], []
            for r in range(sr.n_poses):
                if graspable_from(sr, r, shape, pose, [], hidden):
                    ends = None
                    break
                if sr.reach.access(r, shape, pose, [], hidden) == MANIPULABLE:
                    ends += [p.to for p in sr.moves.pushes(r, [shape], [pose], 0, hidden) if p.to not in ends]
            hit = self._push_moves.put(key, None if ends is None else tuple(ends))
        return hit

    def hidden_alone(self, j: int, pose: Pose2) -> int:
        """The HT poses no robot pose reveals with object j at `pose` alone in the shelf."""
        sr = self.search
        return sr.all_bits & ~revealable(sr, tuple(pose for _ in sr.shapes), {j})

    def pushes_stall(self, poses: tuple[Pose2, ...], revealed: int) -> bool:
        """Whether some object only pushes move keeps a still-hidden pose hidden whatever it is
        pushed through (`tamp.push_only`): then no plan from this state reveals all."""
        sr = self.search
        prerequisites = self.prerequisites(poses)[0]
        for j, shape in enumerate(sr.shapes):
            if prerequisites[j] is None or not sr.arm.is_large(shape):
                continue
            pose = poses[j]
            now = ~revealed & sr.all_bits & self.hidden_alone(j, pose)
            if not now:
                continue
            key = (j, placement_key(shape, pose), now)
            clear = self._pushes_clear.get(key)
            if clear is None:
                clear = self._pushes_clear.put(
                    key,
                    pushes_clear(
                        pose, now, lambda p, h, j=j: self.push_moves(j, p, h), lambda p, j=j: self.hidden_alone(j, p)
                    ),
                )
            if not clear:
                return True
        return False
