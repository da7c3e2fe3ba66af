"""The object-search problem (thesis 4.2): nodes, edge cost, heuristics and action sampling.

A node is (robot pose, object poses, reveal state). An action revealing Δn of the N_HT
poses after elapsed time T and taking t costs (Δn / N)(T + t) (4.8); the sum along a plan
is its expected time to reveal the target. Paths to one state are ranked by g + r T, r the
unrevealed fraction (DESIGN.md), which keeps duplicate detection exact.

Heuristic. The thesis's f_fs (4.10) and greedy f_fg (4.11) relax the problem to "observe
from every pose at once, remove objects, all accessible". The greedy order of removals is
not always the relaxed optimum, so here the relaxation is solved exactly instead: a voxel
is seen once the objects shadowing or holding it are out of the way, so a hidden pose needs
at least k_min(p) = min over robot poses and its reveal-band voxels of the number of such
objects, and at least one action. The bound sum_p (T + w_p) / N, with w_p the cheapest
action's time when k_min = 0 and k_min times the cheapest manipulation bound otherwise,
dominates f_fs and is admissible (moving one object changes any k_min by at most one).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from tamp.actions import (
    MANIPULABLE,
    Action,
    ActionTimer,
    GraspPlace,
    MotionCheck,
    Move,
    ReachChecker,
    access_columns,
)
from tamp.cache import BoundedCache
from tamp.geometry import Pose2, Shape
from tamp.hidden import RevealState, cell_boxes
from tamp.manipulation import ArmGeometry
from tamp.object_moves import ObjectMoves
from tamp.object_ways import ObjectWays
from tamp.placement_grid import PlacementGrid
from tamp.problem import SearchProblem
from tamp.removal_bound import MAX_MASK_OBJECTS, UNSEEABLE, RemovalBound
from tamp.reveal import RevealModel
from tamp.search import Edge
from tamp.search_state import Node, SearchOptions
from tamp.stuck import NeverRevealed, never_revealed

CACHE_ENTRIES = 200_000
"""Most entries of each per-question cache of the search (a memory guard)."""

UNITS_PER_MANIPULATION = 8
"""The heuristic counts manipulation time in whole eighths of the cheapest object's: rounding down
loses at most that much per pose, and the several-cells rule's histogram stays small."""


class ObjectSearch:
    """The object-search problem for `tamp.search.astar`."""

    def __init__(
        self,
        problem: SearchProblem,
        timer: ActionTimer,
        reach: ReachChecker,
        arm: ArmGeometry,
        options: SearchOptions = SearchOptions(),
        check_ahead: MotionCheck | None = None,
    ) -> None:
        self.problem = problem
        self._back_x_m = problem.scene.workspace.max_m[0]
        self._clearance_m = problem.scene.robot.motion.collision_clearance_m
        self.check_ahead = check_ahead
        """Asked of every action the plan makes before its first base move (an executive's next
        steps, from the view it has): an action it refuses is dropped from the search."""
        self.timer = timer
        self.reach = reach
        self.arm = arm
        self.options = options
        self.shapes: tuple[Shape, ...] = tuple(o.shape for o in problem.scene.objects)
        self.n_ht = problem.hidden.n
        self.all_bits = (1 << self.n_ht) - 1
        self.n_poses = len(problem.robot_poses.poses)
        ws = problem.scene.workspace
        self.grid = PlacementGrid(
            ws,
            problem.robot_poses.poses,
            arm,
            options.placement_step_m,
            options.placement_clearance_m,
            options.wall_clearance_m,
            CACHE_ENTRIES,
        )
        self.moves = ObjectMoves(ws, problem.robot_poses.poses, arm, self.grid, reach)
        self.reveal = RevealModel(problem.visibility, problem.hidden)
        self._reveal_cache = BoundedCache(CACHE_ENTRIES)
        self._visible_cache = BoundedCache(CACHE_ENTRIES // 10)
        self._hidden_cells_cache = BoundedCache(CACHE_ENTRIES)
        self._hidden_boxes_cache = BoundedCache(CACHE_ENTRIES)
        self._manip_cache = BoundedCache(CACHE_ENTRIES)
        self.removal = RemovalBound(problem.visibility, problem.hidden, self.n_poses, CACHE_ENTRIES)
        self._t_min = timer.min_action_s()
        start = tuple(o.pose for o in problem.scene.objects)
        self.never = NeverRevealed()
        self.ways = ObjectWays(self, CACHE_ENTRIES)
        if options.settle_never_revealed:
            self.never = never_revealed(self, start)
        # asked with `never` unknown: hidden cells again, and the pushes with fewer cells in the way
        self._hidden_cells_cache = BoundedCache(CACHE_ENTRIES)
        self.ways = ObjectWays(self, CACHE_ENTRIES)
        # Poses no plan reveals are settled from the start (`tamp.stuck`): the goal is the rest.
        self.start_node = Node(problem.robot_poses.start, start, self.never.bits)
        self._ahead: set[Node] = {self.start_node}
        """States the start reaches by arm actions `check_ahead` accepted: their actions are checked too."""

    # -- the search.Problem protocol ---------------------------------------------------------

    def start(self) -> Node:
        return self.start_node

    def is_goal(self, node: Node) -> bool:
        return node.revealed == self.all_bits

    def rank(self, node: Node, g: float, elapsed_s: float) -> float:
        return g + self._remaining(node) * elapsed_s

    def progress(self, node: Node) -> float:
        """How much of HT a node has revealed: what a partial plan is judged by."""
        return node.revealed.bit_count()

    def heuristic(self, node: Node, g: float, elapsed_s: float) -> float:
        r = self._remaining(node)
        if r == 0:
            return 0.0
        return r * elapsed_s + self._removal_weight(node)

    def successors(self, node: Node, g: float, elapsed_s: float) -> Iterator[Edge[Node]]:
        objects = tuple(self.objects(node.poses))
        lazy = self.timer.lazy or (self.check_ahead is not None and node in self._ahead)
        for action, child in self.actions(node):
            # a timer that is not lazy times the action alone (fixed times): no hidden boxes
            t = (
                self.timer.lower_bound_s(node.robot_pose, action, objects)
                if lazy
                else self.timer.time_s(node.robot_pose, action, objects)
            )
            if t is None:
                continue
            delta = (child.revealed & ~node.revealed).bit_count()
            yield Edge(action, child, delta / self.n_ht * (elapsed_s + t), t, delta, exact=not lazy)

    def refine(self, parent: Node, edge: Edge[Node], g: float, elapsed_s: float) -> Edge[Node] | None:
        objects, hidden = tuple(self.objects(parent.poses)), self.hidden_boxes(parent)
        t = self.timer.time_s(parent.robot_pose, edge.action, objects, hidden)
        if t is None:
            return None
        if self.check_ahead is not None and parent in self._ahead:
            if not self.check_ahead(parent.robot_pose, edge.action, objects, hidden):
                return None
            if not isinstance(edge.action, Move):
                self._ahead.add(edge.child)
        return Edge(edge.action, edge.child, edge.revealed / self.n_ht * (elapsed_s + t), t, edge.revealed)

    # -- actions -----------------------------------------------------------------------------

    def grasp_at_rest(self, robot_pose: int, shape: Shape, pose: Pose2) -> float | None:
        """`ArmGeometry.grasp` of an object standing at `pose`, None too where the fingers, stopped
        short for the back board, would close in front of it (`ArmGeometry.holds_before_back`)."""
        robot = self.problem.robot_poses.poses[robot_pose]
        rel = self.arm.grasp(robot, shape, pose)
        if rel is None or not self.arm.holds_before_back(robot, shape, pose, self._back_x_m, self._clearance_m):
            return None
        return rel

    def objects(self, poses: Sequence[Pose2], skip: int = -1) -> list[tuple[Shape, Pose2]]:
        return [(s, p) for k, (s, p) in enumerate(zip(self.shapes, poses)) if k != skip]

    def reveal_bits(self, robot_pose: int, poses: tuple[Pose2, ...], skip: int = -1) -> int:
        """HT poses seen from a robot pose with these objects (object `skip` out of the shelf)."""
        return self.revealed_with(robot_pose, poses if skip < 0 else poses[:skip] + (None,) + poses[skip + 1 :])

    def revealed_with(self, robot_pose: int, present: tuple[Pose2 | None, ...]) -> int:
        """HT poses seen from a robot pose with the objects whose pose is not None."""
        key = (robot_pose, present)
        hit = self._reveal_cache.get(key)
        if hit is None:
            hit = self._reveal_cache.put(key, self.reveal.revealed(self._visible(robot_pose, present)))
        return hit

    def _visible(self, robot_pose: int, present: tuple[Pose2 | None, ...]) -> int:
        """Band voxels seen from a robot pose with the objects whose pose is not None."""
        key = (robot_pose, present)
        hit = self._visible_cache.get(key)
        if hit is None:
            hit = self._visible_cache.put(
                key, self.reveal.visible(robot_pose, [(s, p) for s, p in zip(self.shapes, present) if p is not None])
            )
        return hit

    def hidden_cells(self, revealed: int) -> np.ndarray:
        """Floor cells of the still-possible target poses: obstacles for the arm (4.2.4), those no
        plan reveals included."""
        hit = self._hidden_cells_cache.get(revealed)
        if hit is None:
            hit = self.problem.hidden.cell_mask(~RevealState(revealed & ~self.never.bits, self.n_ht).mask())
            hit.setflags(write=False)  # shared: callers copy before they change it
            self._hidden_cells_cache.put(revealed, hit)
        return hit

    def hidden_boxes(self, node: Node) -> tuple:
        """The still-possible target poses at a node as upright boxes, for the motion layer to keep
        out of; not where an object stands (a perceived hull may reach into space no view saw,
        and the target cannot stand inside it)."""
        key = (node.revealed, node.poses)
        hit = self._hidden_boxes_cache.get(key)
        if hit is None:
            scene = self.problem.scene
            cells = self.hidden_cells(node.revealed).copy()
            for shape, pose in self.objects(node.poses):
                cells &= ~self.grid.footprint_cells(shape, pose)
            hit = self._hidden_boxes_cache.put(key, cell_boxes(cells, scene.workspace, scene.target.shape.height_m))
        return hit

    def access(self, robot_pose: int, poses: tuple[Pose2, ...], j: int, revealed: int, grasping: bool = False) -> int:
        return self.reach.access(
            robot_pose, self.shapes[j], poses[j], self.objects(poses, j), self.hidden_cells(revealed), grasping
        )

    def accessibility_state(self, poses: tuple[Pose2, ...], revealed: int) -> tuple[int, ...]:
        """ACS (4.6): the access class of every object from every robot pose; beyond the thesis,
        for a large object, whether the other objects leave way for its farthest push either way
        (the hand in beside it and along the arc, the object along it)."""
        access = tuple(self.access(r, poses, j, revealed) for r in range(self.n_poses) for j in range(len(poses)))
        return access + self._push_entries(poses)

    def _push_entries(self, poses: tuple[Pose2, ...], moved: int = -1, base: dict | None = None) -> tuple[bool, ...]:
        """For every robot pose, large object and push direction: whether the way of its farthest
        push is clear of the other objects (`ReachChecker.push_blocks`). With `base`
        (`_entries_without(poses, moved)`) only `moved` at its new pose is checked against the
        entries of the others."""
        out = []
        for r, k, d in self._entry_keys():
            if base is not None and k != moved:
                out.append(
                    base[(r, k, d)]
                    and not self.reach.push_blocks(r, self.shapes[k], poses[k], d, self.shapes[moved], poses[moved])
                )
            else:
                out.append(self._entry_clear(r, k, d, poses))
        return tuple(out)

    def _entries_without(self, poses: tuple[Pose2, ...], j: int) -> dict:
        """The push entries of the objects but j, clear of all the others but j."""
        return {(r, k, d): self._entry_clear(r, k, d, poses, skip=j) for r, k, d in self._entry_keys() if k != j}

    def _entry_keys(self) -> list[tuple[int, int, int]]:
        return [
            (r, k, d)
            for r in range(self.n_poses)
            for k, shape in enumerate(self.shapes)
            if self.arm.is_large(shape)
            for d in (1, -1)
        ]

    def _entry_clear(self, r: int, k: int, d: int, poses: tuple[Pose2, ...], skip: int = -1) -> bool:
        return not any(
            self.reach.push_blocks(r, self.shapes[k], poses[k], d, self.shapes[m], poses[m])
            for m in range(len(poses))
            if m not in (k, skip)
        )

    def _acs_without(self, poses: tuple[Pose2, ...], j: int, revealed: int) -> dict[tuple[int, int], int]:
        """Access of every object but j, with j out of the shelf: the part of ACS its placement leaves alone."""
        hidden = self.hidden_cells(revealed)
        out = {}
        for r in range(self.n_poses):
            for k in range(len(poses)):
                if k != j:
                    others = [(s, p) for m, (s, p) in enumerate(zip(self.shapes, poses)) if m not in (j, k)]
                    out[(r, k)] = self.reach.access(r, self.shapes[k], poses[k], others, hidden)
        out["push_entries"] = self._entries_without(poses, j)
        return out

    def _acs_moved(
        self,
        base: dict[tuple[int, int], int],
        poses: tuple[Pose2, ...],
        j: int,
        placed: Sequence[Pose2],
        revealed: int,
        placed_from: int = -1,
    ) -> list[tuple[int, ...]]:
        """ACS (4.6) after object j moved to each of `placed`, from the ACS without j (the same as
        the full check): per robot pose and object, one batched question over all placements.
        `placed_from`: the robot pose `placements` chose them from (`access_columns`)."""
        columns = access_columns(
            self.reach, self.n_poses, self.shapes, poses, j, placed, base, self.hidden_cells(revealed), placed_from
        )
        columns += self._push_columns(poses, j, placed, base["push_entries"])
        return list(zip(*columns)) if columns else [() for _ in placed]

    def _push_columns(self, poses: tuple[Pose2, ...], j: int, placed: Sequence[Pose2], base: dict) -> list[list[bool]]:
        """`_push_entries` after j moved to each of `placed`, one list over the placements per entry."""
        out = []
        for r, k, d in self._entry_keys():
            if k != j:
                clear = base[(r, k, d)]
                out.append(
                    [not b for b in self.reach.push_blocks_all(r, self.shapes[k], poses[k], d, self.shapes[j], placed)]
                    if clear
                    else [False] * len(placed)
                )
            else:
                out.append([self._entry_clear(r, k, d, _replace(poses, j, p)) for p in placed])
        return out

    def actions(self, node: Node) -> list[tuple[Action, Node]]:
        """Every action the search considers at `node`, with the node it leads to."""
        out: list[tuple[Action, Node]] = []
        for r in range(self.n_poses):
            if r != node.robot_pose:
                out.append((Move(r), Node(r, node.poses, node.revealed | self.reveal_bits(r, node.poses))))
        for j in range(len(self.shapes)):
            if self.access(node.robot_pose, node.poses, j, node.revealed) != MANIPULABLE:
                continue
            out.extend(self._grasp_place(node, j))
            if self.arm.is_large(self.shapes[j]):
                out.extend(self._push_aside(node, j))
        return out

    def _grasp_place(self, node: Node, j: int) -> list[tuple[Action, Node]]:
        rel = self.grasp_at_rest(node.robot_pose, self.shapes[j], node.poses[j])
        large = self.arm.is_large(self.shapes[j])
        if rel is None or (large and self.access(node.robot_pose, node.poses, j, node.revealed, True) != MANIPULABLE):
            return []
        r = node.robot_pose
        holding_view = self.options.view_while_holding
        # What is seen when the placement is chosen: with the thesis's view while holding, what j hid too.
        seen = node.revealed | self.reveal_bits(r, node.poses, skip=j) if holding_view else node.revealed
        children = []
        for pose in self.moves.placements(r, self.shapes, node.poses, j, rel, self.hidden_cells(seen)):
            poses = _replace(node.poses, j, pose)
            revealed = seen if holding_view else seen | self.reveal_bits(r, poses)
            children.append((GraspPlace(j, pose), Node(r, poses, revealed)))
        # a large object's class is its push's, which its grasp's placements do not imply
        own = -1 if large else r

        def classes() -> list:
            if holding_view:  # one view for every placement: classes by accessibility alone (4.2.7)
                base = self._acs_without(node.poses, j, seen)
                moved = self._acs_moved(base, node.poses, j, [child.poses[j] for _, child in children], seen, own)
                return [((), acs) for acs in moved]
            # the view depends on the placement, as a push's does: classes by what it reveals too
            return self._classes_by_view(node, j, [child for _, child in children], own)

        return self._sample(children, j, classes)

    def _push_aside(self, node: Node, j: int) -> list[tuple[Action, Node]]:
        children = []
        for push in self.moves.pushes(node.robot_pose, self.shapes, node.poses, j, self.hidden_cells(node.revealed)):
            poses = _replace(node.poses, j, push.to)
            children.append(
                (push, Node(node.robot_pose, poses, node.revealed | self.reveal_bits(node.robot_pose, poses)))
            )
        return self._sample(children, j, lambda: self._classes_by_view(node, j, [child for _, child in children]))

    def _classes_by_view(self, node: Node, j: int, children: Sequence[Node], placed_from: int = -1) -> list:
        """Each child's class (its reveal state, its ACS) where object j's new pose changes what the
        view after the action reveals (a push, 4.2.7): the ACS asked in one batch per reveal state."""
        base = self._acs_without(node.poses, j, node.revealed)
        by_state: dict[int, list[int]] = {}
        for i, child in enumerate(children):
            by_state.setdefault(child.revealed, []).append(i)
        keys: list = [None] * len(children)
        for revealed, members in by_state.items():
            placed = [children[i].poses[j] for i in members]
            for i, acs in zip(members, self._acs_moved(base, node.poses, j, placed, revealed, placed_from)):
                keys[i] = (revealed, acs)
        return keys

    def _sample(self, children: list[tuple[Action, Node]], j: int, classes_of) -> list[tuple[Action, Node]]:
        """One representative per class: the placement hiding the fewest remaining poses (4.2.7).

        `classes_of()` gives each child's class, a pair (extra, ACS): extra is () for
        grasp-and-place with the view while holding, and the reveal state for pushes (4.2.7) and a
        grasp-and-place viewed once the object is down.
        Beyond the thesis (its Figure 5.2 failures), when every representative leaves some object
        inaccessible from every pose, the child that leaves the fewest such objects is kept too.
        """
        if not self.options.sampling or len(children) <= 1:
            return children
        keys = classes_of()
        classes: dict[object, list[int]] = {}
        for i, k in enumerate(keys):
            classes.setdefault(k, []).append(i)
        occlusion = self.occlusions([child for _, child in children], j)

        def order(i: int) -> tuple:
            pose = children[i][1].poses[j]
            return (occlusion[i], -pose.x_m, pose.y_m, pose.yaw_deg)

        kept = [min(members, key=order) for members in classes.values()]  # insertion order: deterministic
        if self.options.widen:
            # objects manipulable from no robot pose, per child
            n = len(self.shapes)
            access = np.array([k[1][: self.n_poses * n] for k in keys]).reshape(len(keys), self.n_poses, n)
            stuck = (access != MANIPULABLE).all(axis=1).sum(axis=1).tolist()
            best_kept = min(stuck[i] for i in kept)
            freeing = [i for i in range(len(children)) if stuck[i] < best_kept]
            if freeing:
                kept.append(min(freeing, key=lambda i: (stuck[i], order(i))))
        return [children[i] for i in kept]

    def occlusions(self, children: Sequence[Node], j: int) -> list[int]:
        """How many remaining HT poses object j hides at its pose in each child, summed over robot
        poses. The children differ in j's pose (and a push's reveal state) only, so the views
        without j are shared and each robot pose's question is asked of all placements at once."""
        views = self.views_without(children[0].poses, j)
        out = [0] * len(children)
        by_state: dict[int, list[int]] = {}
        for i, child in enumerate(children):
            by_state.setdefault(child.revealed, []).append(i)
        for revealed, members in by_state.items():
            remaining = self.all_bits & ~revealed
            total = np.zeros(len(members), dtype=np.int64)
            for r, (without, visible) in enumerate(views):
                among = without & remaining
                if among:
                    blocked = [self.reveal.blocked(r, self.shapes[j], children[i].poses[j]) for i in members]
                    total += among.bit_count() - self.reveal.revealed_counts(visible, blocked, among)
            for i, t in zip(members, total.tolist()):
                out[i] = t
        return out

    def views_without(self, poses: tuple[Pose2, ...], j: int) -> list[tuple[int, int]]:
        """Per robot pose, the HT poses revealed and the band voxels seen with object j out of the shelf."""
        present = poses[:j] + (None,) + poses[j + 1 :]
        return [(self.reveal_bits(r, poses, skip=j), self._visible(r, present)) for r in range(self.n_poses)]

    # -- heuristic ---------------------------------------------------------------------------

    def _remaining(self, node: Node) -> float:
        return (self.n_ht - node.revealed.bit_count()) / self.n_ht if self.n_ht else 0.0

    def removal_counts(self, poses: tuple[Pose2, ...]) -> np.ndarray:
        """`RemovalBound.counts` of the objects at `poses`."""
        return self.removal.counts(poses, self.objects(poses))

    def manipulation_counts(self, poses: tuple[Pose2, ...]) -> tuple[np.ndarray, float]:
        """Per HT pose, a lower bound on the time of the manipulations before some robot pose can
        see it, in whole units of the returned unit (s): k_min, each object in the way at its own
        least manipulation time, with the prerequisites of the objects in the way (`tamp.blockers`)."""
        if not self.options.prerequisite_bound or len(poses) > MAX_MASK_OBJECTS:
            return self.removal_counts(poses), max(self._manipulation_bound(poses), self._t_min)
        prerequisites, weights = self.ways.prerequisites(poses)
        if all(d == 0 for d in prerequisites) and len(set(weights)) == 1:
            # every object in the way costs the same and needs nothing moved first: the count
            return self.removal_counts(poses), weights[0]
        unit = min(weights) / UNITS_PER_MANIPULATION
        return self.removal.counts(poses, self.objects(poses), prerequisites, weights, unit), unit

    def _removal_weight(self, node: Node) -> float:
        """sum over unrevealed poses of the least time before the pose can be seen, / N_HT: one
        action for a pose some pose could see now, else that many manipulations (objects in the
        way and the moves they need first) of at least the cheapest manipulation bound."""
        k, unit = self.manipulation_counts(node.poses)
        if node.revealed:
            k = k[~RevealState(node.revealed, self.n_ht).mask()]
        if (k >= UNSEEABLE).any():
            return math.inf  # a pose only objects that never move hide: no plan from here reveals it
        if self.options.prerequisite_bound and self.ways.pushes_stall(node.poses, node.revealed):
            return math.inf
        weights = np.where(k == 0, self._t_min, np.maximum(k * unit, self._t_min))
        return float(weights.sum()) / self.n_ht

    def _manipulation_bound(self, poses: tuple[Pose2, ...]) -> float:
        hit = self._manip_cache.get(poses)
        if hit is None:
            hit = min(
                self.timer.manipulation_lower_bound_s(r, shape, pose)
                for r in range(self.n_poses)
                for shape, pose in zip(self.shapes, poses)
            )
            self._manip_cache.put(poses, hit)
        return hit


def _replace(poses: tuple[Pose2, ...], j: int, pose: Pose2) -> tuple[Pose2, ...]:
    return poses[:j] + (pose,) + poses[j + 1 :]
