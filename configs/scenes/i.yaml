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
  pose: [0.843765, 0.159645, 330.0]
- id: snack
  shape:
    type: prism
    height: 0.16
    footprint:
    - [-0.04, -0.03]
    - [0.05, -0.02]
    - [0.03, 0.04]
    - [-0.03, 0.03]
  pose: [0.720357, 0.035464, 295.0]
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.728932, -0.096178, 0.0]
- id: small_bottle
  shape: {type: cylinder, radius: 0.025, height: 0.14}
  pose: [0.689083, -0.195975, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.93, -0.13, 0.0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
  jitter: 0.03
