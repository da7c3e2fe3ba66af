"""The object search's state and options (4.7): what a node is, and how the search samples
actions. Apart from `tamp.search_planner` so that what the search is about reads on one page."""

from __future__ import annotations

from dataclasses import dataclass

from tamp.geometry import Pose2


@dataclass(frozen=True, slots=True)
class Node:
    """A search state (4.7)."""

    robot_pose: int
    """Index into the robot pose candidates."""
    poses: tuple[Pose2, ...]
    """Object poses, ordered as the scene's objects."""
    revealed: int
    """Reveal state (4.4) as a bitset over HT."""


@dataclass(frozen=True)
class SearchOptions:
    """How the search samples actions."""

    sampling: bool = True
    """Keep one representative per accessibility class (4.2.7); False: exhaustive A*."""
    placement_step_m: float = 0.03
    """Grid step of candidate placement positions (rounded to whole voxels)."""
    placement_clearance_m: float = 0.02
    """Least free distance between a placed object and any other object."""
    wall_clearance_m: float = 0.01
    """Least free distance between a placed object and the boards."""
    widen: bool = True
    """Also keep, per class, the representative that frees the most blocked objects (beyond the thesis)."""
    settle_never_revealed: bool = True
    """Settle from the start the poses no plan reveals (`tamp.stuck`); False: the thesis's goal, all of HT."""
    prerequisite_bound: bool = True
    """Add to the heuristic's removal bound the moves the objects in the way need first (`tamp.blockers`)."""
    view_while_holding: bool = True
    """The thesis's grasp-and-place (4.2.7): the robot looks while it holds the object, so the
    action reveals what the object hid and its placement may go where that view saw no target.
    False: it looks once the object is put down, so the action reveals what that view sees and
    the placement keeps clear of every pose still possible before the grasp (what a robot that
    does not look while holding can vouch for)."""
