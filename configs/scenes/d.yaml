format: tamp-scene/1
name: d
description: 1 irregular object and 2 PET bottles placed tightly, 3-4 cm apart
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
  pose: [0.861262, 0.055632, 230.0]
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.755257, -0.000542, 0.0]
- id: bottle_2
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.831448, -0.07113, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.95, -0.03, 0.0]
placement:
  gap: [0.03, 0.04]
  target_hidden: true
  jitter: 0.03
