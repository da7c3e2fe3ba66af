format: tamp-scene/1
name: i
description: '1 large irregular object, 1 irregular object, 1 PET bottle and 1 small
  bottle: mixed shapes and sizes'
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985, 0.275, 1.27]
  voxel: 0.01
objects:
- id: tray
  shape:
    type: prism
    height: 0.2
    footprint:
    - [-0.05, -0.08]
    - [0.04, -0.075]
    - [0.055, 0.0]
    - [0.035, 0.085]
    - [-0.045, 0.07]
  pose: [0.76677, 0.166046, 205.0]
- id: snack
  shape:
    type: prism
    height: 0.16
    footprint:
    - [-0.04, -0.03]
    - [0.05, -0.02]
    - [0.03, 0.04]
    - [-0.03, 0.03]
  pose: [0.932477, 0.087783, 175.0]
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.947657, -0.028669, 0.0]
- id: small_bottle
  shape: {type: cylinder, radius: 0.025, height: 0.14}
  pose: [0.855425, -0.004936, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.95, 0.23, 0.0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
