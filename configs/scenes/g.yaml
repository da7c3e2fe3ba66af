format: tamp-scene/1
name: g
description: "1 large box and 2 PET bottles; the box is too wide to grasp from the front and must be pushed aside, but the bottles block it"
robot: ario
workspace:
  min: [0.635, -0.275, 0.93]
  max: [0.985,  0.275, 1.27]
  voxel: 0.01
objects:
  - id: bottle_1
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.7, 0.08, 0]
  - id: bottle_2
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.7, -0.08, 0]
  - id: box
    shape: {type: box, size: [0.08, 0.22, 0.25]}
    pose: [0.82, 0.0, 0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.93, 0.0, 0]
placement:
  gap: [0.03, 0.04]
  target_hidden: true
  jitter: 0.03
