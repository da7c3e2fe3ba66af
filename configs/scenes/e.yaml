format: tamp-scene/1
name: e
description: 1 irregular object, 2 PET bottles and 1 small bottle
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985, 0.275, 1.27]
  voxel: 0.01
objects:
- id: snack
  shape:
    type: prism
    height: 0.16
    footprint:
    - [-0.04, -0.03]
    - [0.05, -0.02]
    - [0.03, 0.04]
    - [-0.03, 0.03]
  pose: [0.677448, -0.150826, 280.0]
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.752661, -0.051668, 0.0]
- id: bottle_2
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.84407, -0.006419, 0.0]
- id: small_bottle
  shape: {type: cylinder, radius: 0.025, height: 0.14}
  pose: [0.677306, 0.000702, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.8, -0.18, 0.0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
  jitter: 0.03
