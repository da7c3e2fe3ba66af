"""The planning problem built from a scene: robot pose candidates, visibility, and HT.

This is where robot and scene numbers are unpacked into the plain values the core's
constructors take (kiss-icp's `get_registration(config)` pattern).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tamp.hidden import HiddenPoses, possible_target_poses
from tamp.visibility import PinholeCamera, View, VisibilityModel, transform_from_xyz_rpy
from tamp.world import RobotPoses, Scene, robot_pose_candidates


@dataclass(frozen=True, eq=False)
class SearchProblem:
    """Everything the search needs that does not change while it runs."""

    scene: Scene
    robot_poses: RobotPoses
    visibility: VisibilityModel
    hidden: HiddenPoses
    """HT from the start observation (4.2.3)."""
    start_view: View
    unobservable: int
    """Poses possible at the start that no candidate pose could see even with the shelf empty;
    left out of `hidden`, since no plan can reveal them."""

    def objects(self) -> list[tuple]:
        return [(o.shape, o.pose) for o in self.scene.objects]


def visibility_model(scene: Scene, robot_poses: RobotPoses, n_layers: int | None = None) -> VisibilityModel:
    """The head camera's visibility model over the layers below the target's height."""
    cam = scene.robot.head_camera
    layers = scene.workspace.layers_below(scene.target.shape.height_m) if n_layers is None else n_layers
    return VisibilityModel(
        scene.workspace,
        PinholeCamera.from_spec(cam),
        transform_from_xyz_rpy(cam.xyz_m, cam.rpy_deg),
        robot_poses.poses,
        n_layers=layers,
    )


def build_problem(
    scene: Scene, robot_poses: RobotPoses | None = None, seen_empty: np.ndarray | None = None
) -> SearchProblem:
    """Robot pose candidates (4.1), the start view and HT for a scene.

    Re-planning mid-run passes the run's candidates (with `start` the current pose) and the
    voxels seen empty by the views the robot really took, the current one included (nx, ny,
    nl): then what is unknown is what none of them saw, not what the candidate would see (the
    robot may stand turned from it, as at the start of a run).
    """
    planning = scene.robot.planning
    poses = robot_poses or robot_pose_candidates(
        scene.workspace, scene.objects, planning.n_poses, planning.d_wr_m, planning.side_pose_offset_m
    )
    vis = visibility_model(scene, poses)
    view = vis.view(poses.start, [(o.shape, o.pose) for o in scene.objects])
    unknown = view.unknown if seen_empty is None else ~seen_empty[:, :, : view.unknown.shape[2]] & ~view.occupied
    hidden = possible_target_poses(
        scene.workspace,
        scene.target.shape,
        unknown,
        planning.yaw_step_deg,
        [(o.shape, o.pose) for o in scene.objects],
        reveal_min_area_m2=planning.reveal_min_area_m2,
    )
    observable = np.zeros(hidden.n, dtype=bool)
    for r in range(len(poses.poses)):
        observable |= hidden.revealed(vis.static_visible(r))
    return SearchProblem(scene, poses, vis, hidden.subset(observable), view, int(hidden.n - observable.sum()))
