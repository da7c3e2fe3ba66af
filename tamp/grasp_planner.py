"""The grasp problem (thesis 4.3): the fastest actions that clear a way to the target and grasp it.

Nodes are (robot pose, object poses with the target last, held object); the edge cost is
the action's time (4.15); the heuristic is (4.16): from the best robot pose, one manipulation
per object blocking the approach to the target, plus the grasp, plus the move there.
Placements block the fewest approach corridors to the target (4.3.4).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from tamp.actions import (
    MANIPULABLE,
    Action,
    ActionTimer,
    GraspPlace,
    GraspTarget,
    Move,
    Place,
    ReachChecker,
    access_columns,
)
from tamp.cache import BoundedCache
from tamp.corridor_reach import mask_bits
from tamp.geometry import Pose2, Shape, grid_footprint_mask, grid_polygon_mask
from tamp.manipulation import ArmGeometry
from tamp.search import Edge
from tamp.search_planner import ObjectSearch, _replace
from tamp.stuck import movable_from

_UNSET = object()
"""A cache's "not computed yet" (None is an answer: not movable from there)."""


@dataclass(frozen=True, slots=True)
class GraspNode:
    robot_pose: int
    poses: tuple[Pose2, ...]
    """The objects' poses, then the target's."""
    held: int = -1
    """Index of the object in the gripper, -1 for none."""
    done: bool = False
    """The target is in the gripper."""


class GraspSearch:
    """The grasp problem for `tamp.search.astar`; reuses the search problem's action generators."""

    def __init__(
        self,
        search: ObjectSearch,
        target_shape: Shape,
        timer: ActionTimer,
        reach: ReachChecker,
        arm: ArmGeometry,
        sampling: bool = True,
        clear_only: bool = False,
    ) -> None:
        self.search = search
        self.clear_only = clear_only
        """For when the model proves no grasp (an object in the target's way is stuck: movable from
        nowhere, e.g. one seen in part that looks too thin to hold): the goal is then the cheapest
        way to clear all else from the target's way, for an executive to act and look again."""
        self.timer = timer
        self.reach = reach
        self.arm = arm
        self.sampling = sampling
        self.shapes = search.shapes + (target_shape,)
        self.target = len(self.shapes) - 1
        self.n_poses = search.n_poses
        ws = search.problem.scene.workspace
        self._cells = ws.cell_xy()
        self._none = np.zeros(ws.shape[:2], dtype=bool)
        self._none.setflags(write=False)
        self._start: GraspNode | None = None
        self._grasp_bounds: dict[tuple, float] = {}
        self._manipulation_bounds: BoundedCache = BoundedCache(65536)
        self._movable: BoundedCache = BoundedCache(65536)
        # The heuristic's parts, pure functions of (robot pose, object poses, held object): the
        # children of one node share their poses, and a move changes only the robot pose.
        self._clearing_bounds: BoundedCache = BoundedCache(65536)
        self._in_the_ways: BoundedCache = BoundedCache(65536)
        # Corridors and footprints are pure functions of poses: kept, as arrays and as int bitsets.
        self._corridors: BoundedCache = BoundedCache(4096)
        self._footprints: BoundedCache = BoundedCache(65536)

    def graspable_somewhere(self, target_pose: Pose2) -> bool:
        """Whether some robot pose could grasp the target with every other object out of the way."""
        return any(self._graspable_from(r, target_pose) for r in range(self.n_poses))

    def _graspable_from(self, robot_pose: int, target_pose: Pose2) -> bool:
        """Whether the target could be grasped from a robot pose with every other object gone."""
        shape = self.shapes[self.target]
        return self.search.grasp_at_rest(robot_pose, shape, target_pose) is not None and self._movable_from(
            robot_pose, shape, target_pose
        )

    def with_start(self, node: GraspNode) -> GraspSearch:
        self._start = node
        return self

    def clearing(self) -> GraspSearch:
        """The same problem in `clear_only` mode, from the same start."""
        gs = GraspSearch(
            self.search, self.shapes[self.target], self.timer, self.reach, self.arm, self.sampling, clear_only=True
        )
        return gs.with_start(self.start())

    def start(self) -> GraspNode:
        assert self._start is not None
        return self._start

    def is_goal(self, node: GraspNode) -> bool:
        if self.clear_only:
            return node.held < 0 and any(
                b is not None and all(self._stuck(node.poses, k) for k in b)
                for b in (self._blocking(r, node.poses) for r in range(self.n_poses))
            )
        return node.done

    def _stuck(self, poses: tuple[Pose2, ...], k: int) -> bool:
        """Whether object k cannot be moved from any robot pose, whatever else is moved."""
        return all(self._in_the_way(r, poses, k, -1) is None for r in range(self.n_poses))

    def rank(self, node: GraspNode, g: float, elapsed_s: float) -> float:
        return g

    def progress(self, node: GraspNode) -> float:
        """How close a node is to a grasp: the objects left out of the target's way from the best
        robot pose (what a partial grasp plan is judged by)."""
        if node.done:
            return float(self.target + 1)
        if node.held >= 0:
            return 0.0  # mid-manipulation: not a place to stop
        counts = [len(b) for b in (self._blocking(r, node.poses) for r in range(self.n_poses)) if b is not None]
        return float(self.target - min(counts)) if counts else 0.0

    def objects(self, poses, skip: int = -1) -> list[tuple[Shape, Pose2]]:
        return [(s, p) for k, (s, p) in enumerate(zip(self.shapes, poses)) if k != skip]

    def corridor_cells(self, robot_pose: int, target_pose: Pose2) -> np.ndarray:
        """The approach corridor to the target from a robot pose (the fixed trajectory of 4.3.3)."""
        return self._corridor(robot_pose, target_pose)[0]

    def _corridor(self, robot_pose: int, target_pose: Pose2) -> tuple[np.ndarray, int]:
        key = (robot_pose, target_pose)
        hit = self._corridors.get(key)
        if hit is None:
            robot = self.search.problem.robot_poses.poses[robot_pose]
            poly = self.arm.corridor(
                robot,
                target_pose.x_m,
                target_pose.y_m,
                0.0,
                self.arm.palm_width_m / 2,
                self.search.problem.scene.workspace.min_m[0],
            )
            mask = grid_polygon_mask(poly, self._cells)
            hit = self._corridors.put(key, (mask, mask_bits(mask)))
        return hit

    def _footprint_bits(self, shape: Shape, pose: Pose2, margin_m: float = 0.0) -> int:
        key = (shape, pose, margin_m)
        hit = self._footprints.get(key)
        if hit is None:
            hit = self._footprints.put(key, mask_bits(grid_footprint_mask(shape, pose, self._cells, margin_m=margin_m)))
        return hit

    def _blocking(self, robot_pose: int, poses: tuple[Pose2, ...], held: int = -1) -> list[int] | None:
        """The objects in the way of grasping the target from a robot pose (exactly what keeps
        the final grasp from being generated: the reach checker's access); None when it cannot
        be grasped from there whatever is moved."""
        target = self.shapes[self.target], poses[self.target]
        if not self._graspable_from(robot_pose, poses[self.target]):
            return None
        return [
            k
            for k in range(self.target)
            if k != held and self.reach.blocks(robot_pose, *target, self.shapes[k], poses[k])
        ]

    def heuristic(self, node: GraspNode, g: float, elapsed_s: float) -> float:
        """(4.16), with the final grasp's own lower bound from each pose instead of T_mani,min, and
        each blocking object's own least manipulation (a bottle is grasped, never pushed)."""
        if node.done:
            return 0.0
        t_mani = self.timer.min_manipulation_s()
        extra = t_mani if node.held >= 0 else 0.0
        objects = tuple(self.objects(node.poses))
        best = np.inf
        for r in range(self.n_poses):
            move = 0.0 if r == node.robot_pose else self.timer.lower_bound_s(node.robot_pose, Move(r), objects)
            # With `clear_only` the goal is the way cleared, not the grasp.
            grasp = 0.0 if self.clear_only else max(t_mani, self._grasp_bound(r, node.poses[self.target], objects))
            best = min(best, self._clearing_bound(r, node.poses, node.held) + grasp + move)
        return float(best + extra)

    def _clearing_bound(self, robot_pose: int, poses: tuple[Pose2, ...], held: int) -> float:
        """The least time to clear the target's way from a robot pose: every object in it must be
        moved, and before that whatever stands in its own way from the pose it is moved from
        (objects move only when manipulated). Over every choice of those poses, the cheapest
        union; inf when some object in the way cannot be moved from anywhere (with `clear_only`
        such a stuck object is left where it is and not counted)."""
        key = (robot_pose, poses, held)
        hit = self._clearing_bounds.get(key)
        if hit is None:
            hit = self._clearing_bounds.put(key, self._clearing_bound_of(robot_pose, poses, held))
        return hit

    def _clearing_bound_of(self, robot_pose: int, poses: tuple[Pose2, ...], held: int) -> float:
        blocking = self._blocking(robot_pose, poses, held)
        if blocking is None:
            return np.inf
        if self.clear_only:
            blocking = [k for k in blocking if not self._stuck(poses, k)]
        first = sum(self._manipulation_bound(self.shapes[k], poses[k]) for k in blocking)
        if not blocking:
            return first
        taken = sum(1 << k for k in blocking)
        unions = {0}
        for k in blocking:
            choices = [
                b & ~taken for b in (self._in_the_way(r, poses, k, held) for r in range(self.n_poses)) if b is not None
            ]
            if not choices:
                return np.inf
            unions = {u | b for u in unions for b in set(choices)}
        second = min(
            sum(self._manipulation_bound(self.shapes[m], poses[m]) for m in range(self.target) if u >> m & 1)
            for u in unions
        )
        return first + second

    def _in_the_way(self, robot_pose: int, poses: tuple[Pose2, ...], k: int, held: int) -> int | None:
        """The objects (bit m) standing in the way of manipulating object k from a robot pose, or
        None if it cannot be manipulated from there whatever is moved (out of reach, a board, no
        grasp fits, or the target in the way)."""
        key = (robot_pose, poses, k, held)
        hit = self._in_the_ways.get(key, _UNSET)
        if hit is _UNSET:
            hit = self._in_the_ways.put(key, self._in_the_way_of(robot_pose, poses, k, held))
        return hit

    def _in_the_way_of(self, robot_pose: int, poses: tuple[Pose2, ...], k: int, held: int) -> int | None:
        shape, pose = self.shapes[k], poses[k]
        if not self._movable_from(robot_pose, shape, pose, poses[self.target]):
            return None
        bits = 0
        for m in range(len(self.shapes)):
            if m not in (k, held) and self.reach.blocks(robot_pose, shape, pose, self.shapes[m], poses[m]):
                if m == self.target:
                    return None
                bits |= 1 << m
        return bits

    def _movable_from(self, robot_pose: int, shape: Shape, pose: Pose2, target_pose: Pose2 | None = None) -> bool:
        """Whether the object could be grasped or pushed from a robot pose with nothing beside it
        but the target at `target_pose`, which stands there until it is grasped: a push whose arc
        or hand would cross it is never made (scene g, draws 0, 8 and 17: the box has no push that
        misses the target, and the search, told it could be pushed, spent its whole limit)."""
        key = (robot_pose, shape, pose, target_pose)
        hit = self._movable.get(key)
        if hit is None:
            # a large object pushed against a board may have no push left
            beside = [] if target_pose is None else [(self.shapes[self.target], target_pose)]
            hit = self._movable.put(key, movable_from(self.search, robot_pose, shape, pose, beside, self._none))
        return hit

    def _manipulation_bound(self, shape: Shape, pose: Pose2) -> float:
        """The least time to move this object out of the way, from whichever robot pose."""
        key = (shape, pose)
        hit = self._manipulation_bounds.get(key)
        if hit is None:
            t_mani = self.timer.min_manipulation_s()
            hit = max(t_mani, min(self.timer.manipulation_lower_bound_s(r, shape, pose) for r in range(self.n_poses)))
            self._manipulation_bounds.put(key, hit)
        return hit

    def _grasp_bound(self, robot_pose: int, target_pose: Pose2, objects: tuple) -> float:
        key = (robot_pose, target_pose)
        hit = self._grasp_bounds.get(key)
        if hit is None:
            hit = self._grasp_bounds[key] = self.timer.lower_bound_s(robot_pose, GraspTarget(), objects)
        return hit

    def successors(self, node: GraspNode, g: float, elapsed_s: float) -> Iterator[Edge[GraspNode]]:
        objects = tuple(self.objects(node.poses))
        lazy = self.timer.lazy
        for action, child in self.actions(node):
            t = (
                self.timer.lower_bound_s(node.robot_pose, action, objects)
                if lazy
                else self.timer.time_s(node.robot_pose, action, objects)
            )
            if t is not None:
                yield Edge(action, child, t, t, exact=not lazy)

    def refine(self, parent: GraspNode, edge: Edge[GraspNode], g: float, elapsed_s: float) -> Edge[GraspNode] | None:
        t = self.timer.time_s(parent.robot_pose, edge.action, tuple(self.objects(parent.poses)))
        return None if t is None else Edge(edge.action, edge.child, t, t)

    def actions(self, node: GraspNode) -> list[tuple[Action, GraspNode]]:
        robot = self.search.problem.robot_poses.poses[node.robot_pose]
        if node.held >= 0:
            j = node.held
            rel = self.arm.grasp(robot, self.shapes[j], node.poses[j])
            if rel is None:
                return []
            children = [
                (Place(j, p), GraspNode(node.robot_pose, _replace(node.poses, j, p)))
                for p in self._placements(node, j, rel)
            ]
            return self._sample(children)
        out: list[tuple[Action, GraspNode]] = []
        for r in range(self.n_poses):
            if r != node.robot_pose:
                out.append((Move(r), GraspNode(r, node.poses)))
        target = (self.shapes[self.target], node.poses[self.target])
        if (
            self._access(node, self.target) == MANIPULABLE
            and self.search.grasp_at_rest(node.robot_pose, *target) is not None
        ):
            out.append((GraspTarget(), GraspNode(node.robot_pose, node.poses, done=True)))
        for j in range(self.target):
            if self._access(node, j) != MANIPULABLE:
                continue
            rel = self.search.grasp_at_rest(node.robot_pose, self.shapes[j], node.poses[j])
            if rel is not None and (
                not self.arm.is_large(self.shapes[j]) or self._access(node, j, grasping=True) == MANIPULABLE
            ):
                children = [
                    (GraspPlace(j, p), GraspNode(node.robot_pose, _replace(node.poses, j, p)))
                    for p in self._placements(node, j, rel)
                ]
                out.extend(self._sample(children))
            if self.arm.is_large(self.shapes[j]):
                out.extend(self._sample(self._pushes(node, j)))
        return out

    def _access(self, node: GraspNode, j: int, grasping: bool = False) -> int:
        return self.reach.access(
            node.robot_pose, self.shapes[j], node.poses[j], self.objects(node.poses, j), self._none, grasping
        )

    def _placements(self, node: GraspNode, j: int, rel: float) -> list[Pose2]:
        # The target counts as an object here; no hidden poses are left.
        return self.search.moves.placements(node.robot_pose, self.shapes, node.poses, j, rel, self._none)

    def _pushes(self, node: GraspNode, j: int) -> list[tuple[Action, GraspNode]]:
        # The target counts as an object here; no hidden poses are left.
        pushes = self.search.moves.pushes(node.robot_pose, self.shapes, node.poses, j, self._none)
        return [(p, GraspNode(node.robot_pose, _replace(node.poses, j, p.to))) for p in pushes]

    def _sample(self, children: list[tuple[Action, GraspNode]]) -> list[tuple[Action, GraspNode]]:
        """Per accessibility class, the pose blocking the fewest target corridors, farthest from the free ones.

        With a lazy (motion-checked) timer the runner-up is kept too: an edge the motion layer
        refuses when it is expanded is dropped, and a class with a single member would go with it.
        """
        if not self.sampling or len(children) <= 1:
            return children
        target = children[0][1].poses[self.target]
        corridor_bits = [self._corridor(r, target)[1] for r in range(self.n_poses)]
        corridor_cells = [self._cells[self._corridor(r, target)[0]] for r in range(self.n_poses)]
        j = children[0][0].obj
        blocked = [
            tuple(bool(self._footprint_bits(self.shapes[j], child.poses[j], 0.01) & c) for c in corridor_bits)
            for _, child in children
        ]
        classes: dict[object, list] = {}
        base = self._access_without(children[0][1].poses, j)
        for i, acs in enumerate(
            self._access_moved(base, children[0][1].poses, j, [child.poses[j] for _, child in children])
        ):
            classes.setdefault(acs, []).append(i)
        # Within a class only the members blocking the fewest corridors compete, by distance.
        contenders = []
        for members in classes.values():
            fewest = min(sum(blocked[i]) for i in members)
            contenders.append([i for i in members if sum(blocked[i]) == fewest])
        distance = self._distances(children, j, sorted(i for c in contenders for i in c), blocked, corridor_cells)
        per_class = 2 if self.timer.lazy else 1
        kept = []
        for members in contenders:
            by_combo: dict[tuple, list] = {}
            for k, i in enumerate(members):
                by_combo.setdefault(blocked[i], []).append(
                    (-distance[i], k, children[i])
                )  # farthest first, then the first generated
            for ranked in by_combo.values():
                kept.extend(ac for _, _, ac in sorted(ranked, key=lambda x: x[:2])[:per_class])
        return kept

    def _distances(
        self, children: list, j: int, which: list[int], blocked: list[tuple], corridor_cells: list[np.ndarray]
    ) -> dict[int, float]:
        """For the children `which`: the mean over the corridors j's placement leaves free of the
        distance to their nearest cell (0 when it blocks them all). All at once per corridor: the
        square root of the least square, which is the least norm (sqrt is monotonic)."""
        x = np.array([children[i][1].poses[j].x_m for i in which])[:, None]
        y = np.array([children[i][1].poses[j].y_m for i in which])[:, None]
        nearest = [
            np.sqrt(np.min((c[None, :, 0] - x) ** 2 + (c[None, :, 1] - y) ** 2, axis=1)) if len(c) else None
            for c in corridor_cells
        ]
        out = {}
        for row, i in enumerate(which):
            free = [r for r, b in enumerate(blocked[i]) if not b]
            out[i] = float(_mean([nearest[r][row] for r in free if nearest[r] is not None])) if free else 0.0
        return out

    def _access_without(self, poses: tuple[Pose2, ...], j: int) -> dict[tuple[int, int], int]:
        """Access of every object but j with j out of the shelf: what j's placement leaves alone."""
        out = {}
        for r in range(self.n_poses):
            for k in range(len(self.shapes)):
                if k != j:
                    others = [(s, p) for m, (s, p) in enumerate(zip(self.shapes, poses)) if m not in (j, k)]
                    out[(r, k)] = self.reach.access(r, self.shapes[k], poses[k], others, self._none)
        return out

    def _access_moved(
        self, base: dict[tuple[int, int], int], poses: tuple[Pose2, ...], j: int, placed: Sequence[Pose2]
    ) -> list[tuple[int, ...]]:
        """The accessibility class (every object from every robot pose) once j stands at each of
        `placed`: the same as checking each against all the others, with only j's new pose
        checked, one batched question per robot pose and object."""
        return list(zip(*access_columns(self.reach, self.n_poses, self.shapes, poses, j, placed, base, self._none)))


def _mean(values: list) -> float:
    """`np.mean` of a short list, to the bit (numpy adds fewer than eight values one by one), without
    its call overhead; nan for none, as numpy gives."""
    if not values:
        return math.nan
    if len(values) < 8:
        return sum(values) / len(values)
    return float(np.mean(values))
