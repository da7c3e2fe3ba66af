format: tamp-scene/1
name: small-target
description: "scene f's shelf and objects with a 3 cm target: a spice jar behind a snack, a cracker box and two bottles"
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
      footprint: [[-0.04, -0.03], [0.05, -0.02], [0.03, 0.04], [-0.03, 0.03]]
    pose: [0.810599, 0.021634, 275.0]
  - id: cracker
    shape:
      type: prism
      height: 0.15
      footprint: [[-0.035, -0.035], [0.04, -0.03], [0.045, 0.02], [0.0, 0.045], [-0.04, 0.02]]
    pose: [0.761695, 0.153844, 45.0]
  - id: bottle_1
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.879431, 0.11773, 0.0]
  - id: bottle_2
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.699109, 0.056177, 0.0]
target:
  shape: {type: cylinder, radius: 0.015, height: 0.08}
  pose: [0.93, 0.02, 0.0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
  jitter: 0.03
