"""Objects no plan can move and the poses only they hide (`tamp.stuck`), checked against the
exhaustive search that does not know of them."""

from __future__ import annotations

import pytest

from tamp.benchmark import TrialSpec, run_trial, summarise, trial_scene
from tamp.planner import PlanOptions, plan_scene
from tamp.search import Limits, astar
from tamp.world import load_scene
from tests.conftest import SAFETY_S, corridor_search


@pytest.fixture(scope="module")
def wedged_tray(scene_paths):
    """Draw 7 of scene i (seed 0, the thesis's reveal rule): the tray stands in the left rear
    corner, too wide for the fingers and with no room to be pushed, in front of 59 possible
    target poses."""
    return trial_scene(load_scene(scene_paths["i"]).with_reveal_min_area(0), 7, 0, "search")


def test_the_exhaustive_search_never_moves_a_stuck_object_nor_reveals_what_it_alone_hides(wedged_tray):
    never = corridor_search(wedged_tray).never
    names = [o.id for o in wedged_tray.objects]
    assert [names[k] for k in never.stuck] == ["tray"]
    assert never.bits.bit_count() > 0
    # The search for all of HT, every placement kept, unaware of the stuck tray: nowhere in the
    # nodes it expands has the tray moved or a pose it was said to hide been revealed.
    blind = corridor_search(wedged_tray, sampling=False, settle_never_revealed=False, prerequisite_bound=False)
    tray = names.index("tray")
    expanded = []
    result = astar(blind, Limits(time_limit_s=SAFETY_S, max_expansions=400), expanded.append)
    assert not result.success and len(expanded) == 400
    assert all(e.node.poses[tray] == wedged_tray.objects[tray].pose for e in expanded)
    assert all(e.node.revealed & never.bits == 0 for e in expanded)
    # The heuristic's prerequisite bound knows the tray never moves: a search for all of HT ends at once.
    aware = corridor_search(wedged_tray, sampling=False, settle_never_revealed=False)
    result = astar(aware, Limits(time_limit_s=SAFETY_S, max_expansions=400))
    assert not result.success and result.stats.expanded == 0


def test_a_plan_says_what_can_never_be_revealed_and_reveals_the_rest(wedged_tray):
    plan = plan_scene(wedged_tray, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=200))
    never = corridor_search(wedged_tray).never
    n = plan.stats["hidden_poses"]
    assert not plan.success
    assert plan.reason.startswith(f"{never.bits.bit_count()} of the {n} possible target poses can never be revealed")
    assert "tray can be neither grasped nor pushed" in plan.reason
    assert plan.stats["stuck_objects"] == ["tray"]
    assert plan.stats["hidden_poses_never_revealed"] == never.bits.bit_count()
    # well within the budget: the search's goal is what can be revealed, and its plan reveals all of it
    assert plan.stats["nodes_expanded"] < 200
    assert plan.partial_revealed == pytest.approx(1 - never.bits.bit_count() / n)


@pytest.mark.parametrize("name", list("abcdefgh"))
def test_nothing_is_stuck_in_the_shipped_scenes(scene_paths, name):
    assert corridor_search(load_scene(scene_paths[name])).never.bits == 0


def test_the_tray_of_scene_i_as_shipped_is_stuck_wider_than_the_fingers_open(scene_paths):
    # The fingers hold an object as it stands: the tray is 15.7-16.8 cm across every approach
    # against the 11 cm they open, and the bottles beside it leave no room to push it.
    from tamp.manipulation import ArmGeometry, width_across
    from tamp.problem import build_problem

    scene = load_scene(scene_paths["i"])
    never = corridor_search(scene).never
    names = [o.id for o in scene.objects]
    assert [names[k] for k in never.stuck] == ["tray"]
    arm = ArmGeometry.from_spec(scene.robot)
    tray = scene.objects[names.index("tray")]
    for robot in build_problem(scene).robot_poses.poses:
        approach = arm.approach_yaw_deg(robot, tray.pose.x_m, tray.pose.y_m)
        assert width_across(tray.shape, tray.pose.yaw_deg - approach) > arm.spread_max_m + 0.04
        assert arm.grasp(robot, tray.shape, tray.pose) is None


@pytest.mark.parametrize(
    "target_xy, never",
    [
        ((0.94, 0.15), True),  # behind the stuck tray
        ((0.93, -0.13), False),  # as shipped: behind bottle_1, which the arm can take away
    ],
)
def test_a_target_only_a_stuck_object_hides_admits_no_solution(scene_paths, target_xy, never):
    import dataclasses

    from tamp.geometry import Pose2
    from tamp.planner import stuck_truth

    scene = load_scene(scene_paths["i"])
    target = dataclasses.replace(scene.target, pose=Pose2(*target_xy, 0.0))
    truth = stuck_truth(dataclasses.replace(scene, target=target))
    assert [scene.objects[k].id for k in truth.stuck] == ["tray"]
    assert truth.target_hidden is never


def test_asking_what_hides_a_target_of_unknown_pose_names_the_field(scene_paths):
    import dataclasses

    from tamp.errors import SceneError
    from tamp.planner import solvable_knowing_target, stuck_truth

    scene = load_scene(scene_paths["i"])
    scene = dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=None))
    for ask in (stuck_truth, solvable_knowing_target):
        with pytest.raises(SceneError, match="target.pose: is needed"):
            ask(scene)


def test_the_benchmark_counts_a_draw_no_plan_exists_for_apart(scene_paths):
    spec = TrialSpec(str(scene_paths["i"]), 7, "proposed", 0, SAFETY_S, 20, max_expansions=200, reveal_min_area_m2=0)
    row = run_trial(spec)
    assert not row["success"] and row["no_plan_exists"]
    assert "| i | 0 / 1 (1 without a plan) |" in summarise([row], ["proposed"])


def test_only_a_proof_counts_a_draw_without_a_plan(scene_paths):
    # g's draw 1 (seed 0): the greedy planner's one path ends without revealing all, which proves
    # nothing; exhaustive A* plans it. Within 2 actions, A* searches every sequence and finds none.
    def rows(max_actions: int) -> list[dict]:
        return [
            run_trial(
                TrialSpec(
                    str(scene_paths["g"]), 1, p, 0, SAFETY_S, max_actions, max_expansions=2000, reveal_min_area_m2=0
                )
            )
            for p in ("greedy", "astar")
        ]

    greedy, astar = rows(20)
    assert not greedy["success"] and not greedy["no_plan_exists"] and astar["success"]
    assert "| g | 0 / 1 | 1 / 1 |" in summarise([greedy, astar], ["greedy", "astar"])
    greedy, astar = rows(2)
    assert not astar["success"] and astar["no_plan_exists"] and astar["reason"].startswith("no action sequence")
    assert not greedy["success"] and not greedy["no_plan_exists"]
    # the draw A* proved has no plan for the greedy planner either
    table = summarise([greedy, astar], ["greedy", "astar"])
    assert "| g | 0 / 1 (1 without a plan) | 0 / 1 (1 without a plan) |" in table


@pytest.mark.parametrize(
    "target_y, solvable",
    [
        # 5 mm from the right board: no room for a 15 mm finger between them, from any pose
        (-0.275 + 0.033 + 0.005, False),
        (-0.03, True),  # as shipped, behind bottle_1
    ],
)
def test_a_plan_told_where_the_target_stands_proves_a_draw_has_none(scene_paths, target_y, solvable):
    """Nothing is stuck in scene a, so only a plan can say whether its target can be had."""
    import dataclasses

    from tamp.geometry import Pose2
    from tamp.planner import solvable_knowing_target, stuck_truth

    scene = load_scene(scene_paths["a"])
    scene = dataclasses.replace(scene, target=dataclasses.replace(scene.target, pose=Pose2(0.93, target_y, 0.0)))
    assert stuck_truth(scene).stuck == ()
    assert solvable_knowing_target(scene, max_expansions=2000) is solvable
    # and coal's exact reach, which the runtime plans with where the corridor leaves nothing to do
    from motion.reach import CoalReach
    from tamp.problem import build_problem

    coal = CoalReach.from_spec(scene.robot, build_problem(scene).robot_poses.poses, scene.workspace)
    assert solvable_knowing_target(scene, max_expansions=2000, reach=coal) is solvable


def test_a_box_too_wide_across_the_fingers_from_in_front_of_the_cell_is_moved_from_beside_it():
    """A 6 x 13 cm box turned -50 degrees hides the target: the arm's approach is radial from the
    shoulder, so from the thesis's candidates the fingers meet it 11.8-14 cm across (11 cm open)
    and it is stuck; a candidate 0.2 m beyond the right side board meets it 8 cm across."""
    import math

    from tamp.geometry import Box, Cylinder, Pose2
    from tamp.manipulation import ArmGeometry
    from tamp.planner import stuck_truth
    from tamp.problem import build_problem
    from tamp.robot_file import load_robot
    from tamp.world import Placement, Scene, SceneObject, Target, Workspace

    robot = load_robot("configs/robots/ario.yaml")
    box = SceneObject("box_1", Box((0.06, 0.13, 0.20)), Pose2(0.76, 0.0, -50.0))
    scene = Scene(
        name="turned-box",
        description="a turned box in front of the target",
        workspace=Workspace((0.635, -0.25, 0.95), (1.0, 0.25, 1.30), 0.01),
        robot=robot,
        objects=(box,),
        target=Target(Cylinder(0.02, 0.10), Pose2(0.89, 0.005, 0.0)),
        placement=Placement(gap_m=(0.03, 0.06), target_hidden=True, jitter_m=0.0),
    )
    beside = scene.with_side_poses(0.2)
    arm = ArmGeometry.from_spec(robot)

    def across_m(robot_pose: Pose2) -> float:  # a rectangle's width across the approach, by hand
        turn = math.radians(box.pose.yaw_deg - arm.approach_yaw_deg(robot_pose, box.pose.x_m, box.pose.y_m))
        return 0.13 * abs(math.cos(turn)) + 0.06 * abs(math.sin(turn))

    poses = build_problem(beside).robot_poses.poses
    assert all(across_m(p) > arm.spread_max_m for p in poses[:3])
    assert across_m(poses[3]) < arm.spread_max_m - 0.02  # the right one (y = -0.45)

    truth = stuck_truth(scene)
    assert truth.stuck == (0,) and truth.target_hidden
    plan = plan_scene(scene, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=100))
    assert not plan.success and "box_1 can be neither grasped nor pushed" in plan.reason

    assert stuck_truth(beside).stuck == ()
    plan = plan_scene(beside, PlanOptions(times="fixed", time_limit_s=SAFETY_S, max_expansions=100))
    assert plan.success and plan.grasp["success"]
    # the box is moved, and the target grasped, only from beside the cell
    found = [a.robot_pose for a in plan.actions if a.type != "move"]
    grasped = [a["robot_pose"] for a in plan.grasp["actions"] if a["type"] != "move"]
    assert grasped and all(r >= 3 for r in found + grasped)
