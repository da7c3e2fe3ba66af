"""The robot file (`tamp-robot/1`, spec/scene-format.md): the base, arm, gripper, push, cameras,
motion limits and planning constants of one robot, validated into a frozen `RobotSpec`."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from pydantic import Field, ValidationError

from tamp.config_files import PositiveFloat, StrictModel, read_yaml, require_mapping, scene_error_from_pydantic
from tamp.errors import SceneError

ROBOT_FORMAT = "tamp-robot/1"


class BaseSpec(StrictModel):
    """The differential-drive base."""

    footprint_radius_m: PositiveFloat = Field(description="radius of the base's circular footprint, m")
    max_linear_speed_m_s: PositiveFloat = Field(description="top forward speed, m/s")
    max_angular_speed_deg_s: PositiveFloat = Field(description="top turn rate, deg/s")
    max_linear_accel_m_s2: PositiveFloat = Field(description="forward acceleration limit, m/s^2")
    max_angular_accel_deg_s2: PositiveFloat = Field(description="turn acceleration limit, deg/s^2")


class ArmSpec(StrictModel):
    """The 5-DOF arm: joint names in the URDF, limits, and the reach of horizontal grasps."""

    joints: tuple[str, ...] = Field(description="arm joint names in URDF order")
    max_joint_speed_deg_s: tuple[PositiveFloat, ...] = Field(description="per joint, deg/s")
    max_joint_accel_deg_s2: tuple[PositiveFloat, ...] = Field(description="per joint, deg/s^2")
    shoulder_xyz_m: tuple[float, float, float] = Field(description="shoulder-yaw axis in the base frame, m")
    reach_min_m: PositiveFloat = Field(description="closest horizontal gripper-centre distance to the shoulder axis, m")
    reach_max_m: PositiveFloat = Field(
        description="farthest horizontal gripper-centre distance to the shoulder axis, m"
    )
    grasp_z_range_m: tuple[float, float] = Field(
        description="gripper-centre heights reachable with a horizontal gripper, m"
    )
    home_deg: tuple[float, ...] = Field(description="tucked arm configuration, deg per joint")


class GripperSpec(StrictModel):
    """The parallel gripper and its gripper area (thesis 3.5.1)."""

    spread_min_m: PositiveFloat = Field(description="narrowest width it can hold, m")
    spread_max_m: PositiveFloat = Field(description="widest opening, m")
    area_depth_m: PositiveFloat = Field(description="gripper area along the approach, m")
    area_width_m: PositiveFloat = Field(description="gripper area across the approach, m")
    finger_length_m: PositiveFloat = Field(description="finger length along the approach, m")
    finger_thickness_m: PositiveFloat = Field(description="finger thickness, m")
    palm_depth_m: PositiveFloat = Field(0.06, description="the palm's length along the approach, behind its face, m")
    fingertip_reach_m: PositiveFloat = Field(
        0.04,
        description="how far the fingertips reach past the grasp point (the fingers' "
        "centre between them) along the approach, m; the palm's face is finger_length_m minus this behind it",
    )
    palm_width_m: PositiveFloat = Field(description="widest part behind the fingers, m")
    hand_height_m: PositiveFloat = Field(
        0.05, description="the closed hand's height, palm and fingers (with the palm horizontal), m"
    )
    grasp_height_fraction: float = Field(gt=0, lt=1, description="grasp height as a fraction of object height")
    max_grasp_height_m: PositiveFloat = Field(description="highest grasp point above the shelf floor, m")


class PushSpec(StrictModel):
    """The push-aside arc (thesis 3.4.3, 3.5.2)."""

    min_angle_deg: PositiveFloat = Field(description="smallest push along the arc, deg")
    max_angle_deg: PositiveFloat = Field(description="largest push along the arc, deg")
    angle_step_deg: PositiveFloat = Field(description="push angles sampled at this step, deg")
    plate_width_m: PositiveFloat = Field(description="span of the blocking plates, m")
    hand_upright: bool = Field(
        False,
        description="push with the wrist rolled a quarter turn: the closed hand is then "
        "gripper.hand_height_m wide across the push instead of the palm's width",
    )


class CameraSpec(StrictModel):
    """A pinhole RGB-D camera; its body frame is x forward, y left, z up."""

    width_px: int = Field(gt=0, description="image width, px")
    height_px: int = Field(gt=0, description="image height, px")
    fx_px: PositiveFloat = Field(description="focal length x, px")
    fy_px: PositiveFloat = Field(description="focal length y, px")
    cx_px: float = Field(description="principal point x, px")
    cy_px: float = Field(description="principal point y, px")
    min_range_m: PositiveFloat = Field(description="nearest depth measured, m")
    max_range_m: PositiveFloat = Field(description="farthest depth measured, m")
    parent_link: str = Field("base_link", description="frame the mounting is given in")
    xyz_m: tuple[float, float, float] = Field(description="mounting position in the parent frame, m")
    rpy_deg: tuple[float, float, float] = Field(description="mounting roll, pitch (positive looks down), yaw, deg")


class MotionSpec(StrictModel):
    """Motion planning for `--times motion`: planner choice, resolution and fixed overheads."""

    planner: Literal["RRTConnect", "RRT", "KPIECE1", "BKPIECE1", "LBKPIECE1", "PRM"] = Field(
        "RRTConnect", description="OMPL geometric planner"
    )
    plan_timeout_s: PositiveFloat = Field(1.0, description="time per motion query, s")
    collision_clearance_m: float = Field(0.005, ge=0, description="security margin of collision checks, m")
    held_clearance_m: float | None = Field(
        None,
        ge=0,
        description="security margin of a held object's checks against the boards and other objects on the "
        "motions planned through free space, m (what the object strays from the gripper's model of it while "
        "carried; the straight moves out of and into its place keep collision_clearance_m, as the planner's reach "
        "and placements do; default: collision_clearance_m)",
    )
    held_prism_clearance_m: float | None = Field(
        None,
        ge=0,
        description="a held prism's margin on the motions planned through free space, m: the closing fingers may "
        "turn a polygon whose faces are not parallel, and in MuJoCo a held snack strays a median 12 mm, a bottle "
        "6 mm (benchmarks/held_in_physics.py); on the straight moves it keeps held_clearance_m; default: as any "
        "other object's",
    )
    check_step_deg: PositiveFloat = Field(1.0, description="joint-space resolution of segment checks, deg")
    approach_offset_m: PositiveFloat = Field(0.05, description="pre-grasp stand-off in front of the shelf, m")
    lift_m: PositiveFloat = Field(0.02, description="a held object is lifted this far off the floor before it moves, m")
    observe_s: float = Field(2.0, ge=0, description="capture and perception of one observation, s")
    relocalize_s: float = Field(1.5, ge=0, description="relocalisation before an arm motion, s")
    gripper_s: float = Field(1.0, ge=0, description="gripper open or close, s")
    settle_s: float = Field(0.5, ge=0, description="settling per arm motion, s")


class ActionTimes(StrictModel):
    """The thesis's fixed action times (5.1)."""

    move: PositiveFloat = Field(description="platform move, s")
    grasp_place: PositiveFloat = Field(description="grasp an object and place it, s")
    push_aside: PositiveFloat = Field(description="push an object aside, s")
    grasp_target: PositiveFloat = Field(description="grasp the target, s")


class PlanningSpec(StrictModel):
    """Numbers of the planner that belong to the robot."""

    n_poses: int = Field(ge=1, le=9, description="N_r, robot pose candidates (4.1)")
    d_wr_m: PositiveFloat = Field(description="robot to the workspace's shallower bound, m")
    yaw_step_deg: PositiveFloat = Field(description="orientation unit of object poses, deg")
    action_times_s: ActionTimes
    reveal_min_area_m2: float = Field(
        default=0.0,
        ge=0.0,
        le=0.01,
        description="top-view area of a possible target pose's footprint a view must see above half the target's "
        "height to count it revealed, m^2 (whole voxels, at most the footprint); 0, the default of a file without "
        "it, is the thesis's one voxel. ario.yaml gives where perception's detector recognises a target seen in part "
        "(benchmarks/reveal_detector.py)",
    )
    side_pose_offset_m: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="two more robot pose candidates, on the candidates' line this far beyond each side board, "
        "facing the objects, m: the arm's approach is radial from the shoulder (no wrist yaw), so only another base "
        "pose meets an object turned another way, and a box too wide across the fingers as it stands, or a push "
        "whose arc sweeps where only it hides, from in front of the cell may fit from beside it. 0, the default and "
        "ario.yaml's: the thesis's N_r candidates only",
    )


class RobotFile(StrictModel):
    format: Literal["tamp-robot/1"]
    name: str
    urdf: str = Field(description="URDF path relative to the robot file")
    base: BaseSpec
    arm: ArmSpec
    gripper: GripperSpec
    push: PushSpec
    head_camera: CameraSpec
    wrist_camera: CameraSpec
    motion: MotionSpec = MotionSpec()
    planning: PlanningSpec


@dataclass(frozen=True)
class RobotSpec:
    """A validated robot: the file's content plus where its URDF is."""

    name: str
    urdf_path: Path
    base: BaseSpec
    arm: ArmSpec
    gripper: GripperSpec
    push: PushSpec
    head_camera: CameraSpec
    wrist_camera: CameraSpec
    motion: MotionSpec
    planning: PlanningSpec
    source: Path


def with_reveal_min_area(robot: RobotSpec, area_m2: float) -> RobotSpec:
    """The robot planning under another reveal rule (0: the thesis's one voxel)."""
    planning = robot.planning.model_copy(update={"reveal_min_area_m2": float(area_m2)})
    return dataclasses.replace(robot, planning=planning)


def with_side_poses(robot: RobotSpec, offset_m: float) -> RobotSpec:
    """The robot planning with candidates this far beside the cell (0: the thesis's N_r only)."""
    planning = robot.planning.model_copy(update={"side_pose_offset_m": float(offset_m)})
    return dataclasses.replace(robot, planning=planning)


def load_robot(path: str | Path) -> RobotSpec:
    """Load and validate a robot file (`configs/robots/*.yaml`)."""
    path = Path(path)
    data = read_yaml(path)
    require_mapping(data, path)
    try:
        robot = RobotFile.model_validate(data)
    except ValidationError as exc:
        raise scene_error_from_pydantic(path, exc) from None
    urdf = (path.parent / robot.urdf).resolve()
    if not urdf.is_file():
        raise SceneError(path, "urdf", f"file {urdf} does not exist")
    arm = robot.arm
    n = len(arm.joints)
    for name in ("max_joint_speed_deg_s", "max_joint_accel_deg_s2", "home_deg"):
        if len(getattr(arm, name)) != n:
            raise SceneError(path, f"arm.{name}", f"needs one value per joint ({n})")
    if arm.reach_min_m >= arm.reach_max_m:
        raise SceneError(path, "arm.reach_min_m", "must be below arm.reach_max_m")
    if robot.gripper.spread_min_m >= robot.gripper.spread_max_m:
        raise SceneError(path, "gripper.spread_min_m", "must be below gripper.spread_max_m")
    if robot.push.min_angle_deg > robot.push.max_angle_deg:
        raise SceneError(path, "push.min_angle_deg", "must not exceed push.max_angle_deg")
    for cam in ("head_camera", "wrist_camera"):
        spec: CameraSpec = getattr(robot, cam)
        if spec.min_range_m >= spec.max_range_m:
            raise SceneError(path, f"{cam}.min_range_m", "must be below max_range_m")
    return RobotSpec(
        name=robot.name,
        urdf_path=urdf,
        base=robot.base,
        arm=robot.arm,
        gripper=robot.gripper,
        push=robot.push,
        head_camera=robot.head_camera,
        wrist_camera=robot.wrist_camera,
        motion=robot.motion,
        planning=robot.planning,
        source=path.resolve(),
    )
