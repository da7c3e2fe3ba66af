# ARIO: differential-drive base, 5-DOF arm with a parallel gripper, head and wrist RGB-D cameras.
# Units are in the field names: _m metres, _deg degrees, _s seconds, _px pixels.
# Frames: base = on the floor under the wheel axle centre, x forward, y left, z up.
format: tamp-robot/1
name: ario
urdf: ario.urdf                       # relative to this file; primitive collision geometry only

base:
  footprint_radius_m: 0.28            # the base's circular footprint for collision with the shelf
  max_linear_speed_m_s: 0.25
  max_angular_speed_deg_s: 40.0
  max_linear_accel_m_s2: 0.3
  max_angular_accel_deg_s2: 60.0

arm:
  joints: [shoulder_yaw, shoulder_pitch, elbow_pitch, wrist_pitch, wrist_roll]
  max_joint_speed_deg_s: [45.0, 40.0, 45.0, 60.0, 90.0]
  max_joint_accel_deg_s2: [90.0, 80.0, 90.0, 120.0, 180.0]
  shoulder_xyz_m: [0.15, 0.0, 1.05]   # the shoulder-yaw axis in the base frame
  reach_min_m: 0.30                   # horizontal distance shoulder axis -> gripper centre, horizontal grasps
  reach_max_m: 0.85
  grasp_z_range_m: [0.94, 1.20]       # heights of the gripper centre the arm reaches with a horizontal gripper
  home_deg: [0.0, -70.0, 140.0, -70.0, 0.0]   # tucked, gripper horizontal, in front of the body

gripper:
  spread_min_m: 0.02                  # the narrowest object width it holds
  spread_max_m: 0.11                  # the widest opening
  area_depth_m: 0.06                  # gripper area (thesis 3.5.1): along the approach direction
  area_width_m: 0.11                  # gripper area: across the approach direction
  finger_length_m: 0.07
  finger_thickness_m: 0.015
  palm_depth_m: 0.06                  # the palm's length along the approach behind its face (ario.urdf gripper_link)
  fingertip_reach_m: 0.04             # fingertips past the grasp point along the approach (ario.urdf: fingers 0.06-0.13, centre 0.09)
  palm_width_m: 0.14                  # the widest part behind the fingers, swept along the approach
  hand_height_m: 0.05                 # the closed hand's height with the palm horizontal (ario.urdf gripper_link)
  grasp_height_fraction: 0.5          # grasp point height as a fraction of the object's height
  max_grasp_height_m: 0.12            # above the shelf floor

push:
  min_angle_deg: 10.0                 # thesis 3.5.2: push at least this far so the object settles
  max_angle_deg: 40.0
  angle_step_deg: 5.0
  plate_width_m: 0.14                 # the blocking plates' span (thesis Figure 3.6)
  hand_upright: true                  # push with the wrist rolled a quarter turn: 5 cm wide across the push, not 14

head_camera:                          # Xtion Pro Live-like
  width_px: 640
  height_px: 480
  fx_px: 570.3
  fy_px: 570.3
  cx_px: 319.5
  cy_px: 239.5
  min_range_m: 0.35
  max_range_m: 3.5
  xyz_m: [0.05, 0.0, 1.30]            # in the base frame, above the arm and the shelf cell
  rpy_deg: [0.0, 17.0, 0.0]           # roll, pitch (positive looks down), yaw; camera body frame x forward

wrist_camera:                         # DS325-like near-range camera on the wrist
  width_px: 320
  height_px: 240
  fx_px: 224.5
  fy_px: 230.5
  cx_px: 159.5
  cy_px: 119.5
  min_range_m: 0.15
  max_range_m: 1.0
  parent_link: wrist_link
  xyz_m: [0.05, 0.0, 0.06]
  rpy_deg: [0.0, 10.0, 0.0]

motion:                               # motion-planned action times (--times motion)
  planner: RRTConnect                 # OMPL geometric planner
  plan_timeout_s: 1.0                 # per motion query
  collision_clearance_m: 0.005        # security margin of every collision check
  held_clearance_m: 0.01              # a held object's margin from boards and objects: a bottle strays 6 mm (median)
  held_prism_clearance_m: 0.02        # a held prism's on carries: the fingers may turn it (in MuJoCo it strays ~12 mm)
  check_step_deg: 1.0                 # joint-space resolution of segment checks
  approach_offset_m: 0.05             # pre-grasp stand-off in front of the shelf's open face
  lift_m: 0.02                        # a held object is lifted off the floor before it moves
  observe_s: 2.0                      # head capture + perception after a move / while holding
  relocalize_s: 1.5                   # kiss-icp relocalisation before an arm motion (4.4.4)
  gripper_s: 1.0                      # open or close
  settle_s: 0.5                       # per arm motion, before and after

planning:
  n_poses: 3                          # N_r, robot pose candidates (thesis 4.1)
  side_pose_offset_m: 0.0             # > 0: two more candidates this far beyond the side boards (docs/contracts.md)
  d_wr_m: 0.635                       # distance robot -> shallower bound of the workspace
  yaw_step_deg: 5.0                   # the orientation unit of object and target poses (thesis 3.3)
  action_times_s:                     # the thesis's fixed times (5.1); grasp_target as grasp_place
    move: 45.0
    grasp_place: 80.0
    push_aside: 60.0
    grasp_target: 80.0
  reveal_min_area_m2: 0.0006          # a view reveals a possible target pose when it sees 6 cm^2 of its footprint
                                      # above half its height (0: the thesis's one voxel); benchmarks/reveal_detector.py
