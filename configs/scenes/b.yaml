format: tamp-scene/1
name: b
description: 3 PET bottles placed tightly, 3-4 cm apart
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985, 0.275, 1.27]
  voxel: 0.01
objects:
- id: bottle_1
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.698222, -0.05597, 0.0]
- id: bottle_2
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.776812, -0.11786, 0.0]
- id: bottle_3
  shape: {type: cylinder, radius: 0.033, height: 0.22}
  pose: [0.846589, -0.187327, 0.0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.87, -0.06, 0.0]
placement:
  gap: [0.03, 0.04]
  target_hidden: true
  jitter: 0.03
