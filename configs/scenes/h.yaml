format: tamp-scene/1
name: h
description: "5 PET bottles; the rear row is blocked and stops the robot from placing objects behind it"
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985,  0.275, 1.27]
  voxel: 0.01
objects:
  - id: bottle_1
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.7, 0.11, 0]
  - id: bottle_2
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.7, 0.0, 0]
  - id: bottle_3
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.7, -0.11, 0]
  - id: bottle_4
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.8, 0.055, 0]
  - id: bottle_5
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.8, -0.055, 0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.92, 0.0, 0]
placement:
  gap: [0.03, 0.04]
  target_hidden: true
  jitter: 0.03
