"""The `tamp` commands that work from files, without a robot: `replan` (a recorded run or a
ROS 2 bag, planned again) and `perceive` (a scene's simulated view through perception)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.table import Table

from tamp.cli_io import EXIT_NO_PLAN, check_limits, emit_plan, err, fail
from tamp.errors import SceneError, TampError


def perceive(
    scene_path: Path = typer.Argument(..., metavar="SCENE.yaml", help="the true scene: rendered, and scored against"),
    pose: int | None = typer.Option(None, "--pose", help="robot pose candidate to look from (default the start)"),
    cloud: Path | None = typer.Option(
        None,
        "--cloud",
        help="perceive this recorded cloud (PLY / PCD, head optical frame at --pose) instead of rendering",
    ),
    seed: int = typer.Option(0, "--seed", help="seed of the sensor noise and the RANSAC fits"),
    noise: bool = typer.Option(True, "--noise/--no-noise", help="sensor noise on the rendered cloud"),
    prior_margin: float = typer.Option(
        0.08, "--prior-margin", help="the rough workspace prior: the true cell grown by this, m"
    ),
) -> None:
    """Perceive the shelf from one head cloud and print the recovered scene (tamp-scene/1 YAML) on stdout;
    a table of its errors against the truth goes to stderr."""
    import time

    import numpy as np
    import yaml

    from perception.render import TARGET_RGB, SensorNoise, T_world_optical, camera_for, render_items
    from perception.workspace import WorkspacePrior
    from perception.world_model import observe, scene_from_observation, target_model
    from tamp.problem import build_problem
    from tamp.world import load_scene, scene_to_dict

    try:
        truth = load_scene(scene_path)
        problem = build_problem(truth)
        poses = problem.robot_poses
        k = poses.start if pose is None else pose
        if not 0 <= k < len(poses.poses):
            raise SceneError("--pose", "value", f"must be a robot pose candidate 0..{len(poses.poses) - 1}")
        cam = truth.robot.head_camera
        T = T_world_optical(cam, poses.poses[k])
        target = (truth.target.shape, truth.target.pose) if truth.target.pose is not None else None
        sensor = camera_for(
            cam, truth.workspace, render_items([(o.id, o.shape, o.pose) for o in truth.objects], target)
        )
        if cloud is not None:
            from perception.pointcloud import read_cloud

            if not cloud.is_file():
                raise SceneError(cloud, "(file)", "does not exist")
            pts, rgb = read_cloud(str(cloud))
            if len(pts) == 0:
                raise SceneError(cloud, "(points)", "holds no points")
            pts = pts @ T[:3, :3].T + T[:3, 3]
        else:
            frame = sensor.render(T, np.random.default_rng(seed), SensorNoise() if noise else None)
            pts, rgb, _ = frame.world_points(T)
        start = time.perf_counter()
        model = target_model(
            truth.workspace, truth.target.shape, TARGET_RGB, sensor, T_world_optical(cam, poses.poses[poses.start])
        )
        obs = observe(
            pts,
            rgb.astype(float),
            T[:3, 3],
            WorkspacePrior.around(truth.workspace, prior_margin),
            truth.workspace.voxel_m,
            model,
            truth.target.shape,
            np.random.default_rng(seed),
            truth.robot.planning.yaw_step_deg,
            cell_fallback=truth.workspace,
        )
        elapsed = time.perf_counter() - start
        scene = scene_from_observation(obs, truth, name=f"{truth.name}-perceived")
    except TampError as exc:
        fail(exc)
        return
    if obs.cell_from_prior:
        from perception.workspace import prior_warning

        err.print(prior_warning(obs.cell_from_prior))
    sys.stdout.write(yaml.safe_dump(scene_to_dict(scene), sort_keys=False, default_flow_style=None))
    _print_perception_errors(truth, scene, obs, elapsed)


def _print_perception_errors(truth, scene, obs, elapsed_s: float) -> None:
    from perception.evaluation import match_objects

    table = Table(title=f"perceived in {elapsed_s * 1000:.0f} ms; errors against the truth", title_justify="left")
    for col in ("true", "perceived", "class", "position mm", "yaw deg", "height mm"):
        table.add_column(col)
    ws_err = max(
        max(abs(a - b) for a, b in zip(scene.workspace.min_m, truth.workspace.min_m)),
        max(abs(a - b) for a, b in zip(scene.workspace.max_m, truth.workspace.max_m)),
    )
    for row in match_objects(truth, scene):
        table.add_row(
            row.true_id,
            row.perceived_id or "-",
            row.classes,
            _mm(row.position_m),
            "-" if row.yaw_deg is None else f"{row.yaw_deg:.1f}",
            _mm(row.height_m),
        )
    err.print(table)
    err.print(f"workspace bounds: worst error {ws_err * 1000:.1f} mm", highlight=False)


def _mm(v: float | None) -> str:
    return "-" if v is None else f"{v * 1000:.1f}"


def replan(
    log_path: Path = typer.Argument(
        ..., metavar="LOG.mcap", help="a recording of tamp run / simulate, or a ROS 2 bag in MCAP"
    ),
    at: float | None = typer.Option(
        None,
        "--at",
        help="log time, s: plan from the views up to it (default: a recording's first plan, a bag's last cloud)",
    ),
    plan_index: int | None = typer.Option(
        None, "--plan", help="on a recording: the runtime's planning call number N (0 = the first) instead of --at"
    ),
    scene_path: Path | None = typer.Option(
        None,
        "--scene",
        help="scene template (robot, shelf prior, target shape): required for a bag, replaces a recording's",
    ),
    planner: str | None = typer.Option(None, "--planner", help="proposed | greedy | astar (default: as recorded)"),
    times: str | None = typer.Option(None, "--times", help="fixed | motion (default: as recorded)"),
    time_limit: float | None = typer.Option(None, "--time-limit", help="planning time limit, s (default: as recorded)"),
    max_expansions: int | None = typer.Option(
        None, "--max-expansions", help="node budget of each search (default: as recorded)"
    ),
    seed: int | None = typer.Option(None, "--seed", help="seed (default: as recorded)"),
    reach: str | None = typer.Option(
        None,
        "--reach",
        help="accessibility: corridor (coal when it leaves nothing to do) or coal (default: as recorded)",
    ),
    json_path: str | None = typer.Option(None, "--json", help="write the plan JSON here (- for stdout)"),
    no_timing: bool = typer.Option(
        False, "--no-timing", help="leave wall-clock planning time out of the JSON (byte-stable output)"
    ),
    rrd: Path | None = typer.Option(
        None, "--rrd", help="write a rerun recording of the rebuilt scene, the plan and the search tree here"
    ),
    cloud_topic: str = typer.Option("/head/points", "--cloud-topic", help="sensor_msgs/msg/PointCloud2 topic"),
    odom_topic: str = typer.Option("/odom", "--odom-topic", help="nav_msgs/msg/Odometry topic"),
    tf_topic: str = typer.Option(
        "/tf", "--tf-topic", help="tf2_msgs/msg/TFMessage topic (its static twin is <topic>_static)"
    ),
    world_frame: str = typer.Option("world", "--world-frame", help="the fixed frame of /tf (map, odom, ...)"),
    base_frame: str = typer.Option("base_link", "--base-frame", help="the robot's base frame"),
) -> None:
    """Plan offline from a recorded run or a ROS 2 bag: rebuild the world model from the clouds and base
    poses, then plan."""
    from bridge.recording import Topics
    from bridge.replan import replan as replan_log
    from tamp.planner import PLANNERS
    from tamp.world import load_scene

    if planner is not None and planner not in PLANNERS:
        fail(SceneError("--planner", "value", f"must be one of {', '.join(PLANNERS)}"))
    if times is not None and times not in ("motion", "fixed"):
        fail(SceneError("--times", "value", "must be motion or fixed"))
    if reach is not None and reach not in ("corridor", "coal"):
        fail(SceneError("--reach", "value", "must be corridor or coal"))
    check_limits(time_limit, None, max_expansions)
    topics = Topics(
        cloud=cloud_topic,
        odom=odom_topic,
        tf=tf_topic,
        tf_static=f"{tf_topic}_static",
        world_frame=world_frame,
        base_frame=base_frame,
    )
    tree = None
    if rrd is not None:
        from bridge.viz import TreeRecorder

        tree = TreeRecorder()
    try:
        template = load_scene(scene_path) if scene_path is not None else None
        result = replan_log(
            log_path,
            at,
            template,
            {
                "planner": planner,
                "times": times,
                "time_limit_s": time_limit,
                "max_expansions": max_expansions,
                "seed": seed,
                "reach": reach,
            },
            topics,
            on_expand=tree,
            plan_index=plan_index,
        )
    except TampError as exc:
        fail(exc)
        return
    for note in result.notes:
        err.print(f"[yellow]note:[/] {note}", highlight=False)
    plan = result.plan
    if tree is not None:
        from bridge.viz import write_plan_rrd

        write_plan_rrd(rrd, result.problem, plan, tree)
    emit_plan(plan, json_path, no_timing)
    err.print(
        f"planned from {result.views} view(s) up to {result.at_s:.3f} s of the log"
        + (
            ""
            if result.matches is None
            else "; the same plan as the runtime made, byte for byte"
            if result.matches
            else "; it differs from the plan the runtime made then (options changed, or the time limit cut a "
            "search short)"
        ),
        highlight=False,
    )
    if not plan.success and not (plan.grasp and plan.grasp.get("success")):
        raise typer.Exit(EXIT_NO_PLAN)
