format: tamp-scene/1
name: a
description: 3 PET bottles placed loosely, 6-7 cm apart
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985, 0.275, 1.27]
  voxel: 0.01
objects:
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.733027, -0.021369, 0.0]
- id: bottle_2
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.827711, 0.06949, 0.0]
- id: bottle_3
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.692448, 0.098692, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.93, -0.03, 0.0]
placement:
  gap: [0.06, 0.07]
  target_hidden: true
  jitter: 0.03
