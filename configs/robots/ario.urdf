<?xml version="1.0"?>
<!-- ARIO: differential-drive base, 5-DOF arm (yaw, pitch, pitch, pitch, roll) with a parallel
     gripper, head RGB-D camera. Primitive collision geometry only. Frames as in ario.yaml. -->
<robot name="ario">
  <link name="base_link">
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.28" length="0.4"/></geometry></collision>
  </link>
  <link name="torso_link">
    <collision><origin xyz="0 0 0.35"/><geometry><box size="0.2 0.3 0.7"/></geometry></collision>
  </link>
  <joint name="torso_fixed" type="fixed">
    <parent link="base_link"/><child link="torso_link"/><origin xyz="-0.05 0 0.4"/>
  </joint>
  <link name="head_link">
    <collision><origin xyz="0 0 0"/><geometry><box size="0.06 0.18 0.05"/></geometry></collision>
  </link>
  <joint name="head_fixed" type="fixed">
    <parent link="base_link"/><child link="head_link"/><origin xyz="0.05 0 1.30"/>
  </joint>
  <link name="head_camera_link"/>
  <joint name="head_camera_fixed" type="fixed">
    <parent link="head_link"/><child link="head_camera_link"/><origin xyz="0 0 0" rpy="0 0.296706 0"/>
  </joint>
  <link name="shoulder_mount_link"/>
  <joint name="shoulder_mount_fixed" type="fixed">
    <parent link="base_link"/><child link="shoulder_mount_link"/><origin xyz="0.15 0 1.05"/>
  </joint>
  <link name="shoulder_link">
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.05" length="0.1"/></geometry></collision>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="shoulder_mount_link"/><child link="shoulder_link"/><origin xyz="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-1.5708" upper="1.5708" effort="40" velocity="0.785"/>
  </joint>
  <link name="upper_arm_link">
    <collision><origin xyz="0.175 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.035" length="0.35"/></geometry></collision>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/><origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5708" upper="1.5708" effort="40" velocity="0.698"/>
  </joint>
  <link name="forearm_link">
    <collision><origin xyz="0.175 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.03" length="0.35"/></geometry></collision>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/><origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="30" velocity="0.785"/>
  </joint>
  <link name="wrist_link">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_link"/><child link="wrist_link"/><origin xyz="0.35 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" effort="20" velocity="1.047"/>
  </joint>
  <link name="gripper_link">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.14 0.05"/></geometry></collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_link"/><child link="gripper_link"/><origin xyz="0.06 0 0"/>
    <axis xyz="1 0 0"/><limit lower="-3.1416" upper="3.1416" effort="10" velocity="1.571"/>
  </joint>
  <link name="finger_left_link">
    <collision><origin xyz="0.035 0 0"/><geometry><box size="0.07 0.015 0.04"/></geometry></collision>
  </link>
  <joint name="finger_left_fixed" type="fixed">
    <parent link="gripper_link"/><child link="finger_left_link"/><origin xyz="0.06 0.0625 0"/>
  </joint>
  <link name="finger_right_link">
    <collision><origin xyz="0.035 0 0"/><geometry><box size="0.07 0.015 0.04"/></geometry></collision>
  </link>
  <joint name="finger_right_fixed" type="fixed">
    <parent link="gripper_link"/><child link="finger_right_link"/><origin xyz="0.06 -0.0625 0"/>
  </joint>
  <link name="gripper_center_link"/>
  <joint name="gripper_center_fixed" type="fixed">
    <parent link="gripper_link"/><child link="gripper_center_link"/><origin xyz="0.09 0 0"/>
  </joint>
  <link name="wrist_camera_link"/>
  <joint name="wrist_camera_fixed" type="fixed">
    <parent link="wrist_link"/><child link="wrist_camera_link"/><origin xyz="0.05 0 0.06" rpy="0 0.174533 0"/>
  </joint>
</robot>
