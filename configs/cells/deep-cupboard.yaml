format: tamp-scene/1
name: deep-cupboard
description: "a cupboard 50 cm wide and 45 cm deep: two bottles, a snack box and a bottle further back hide a tin at the back"
robot: ario
workspace:
  min: [0.635, -0.25, 0.93]
  max: [1.085, 0.25, 1.25]
  voxel: 0.01
objects:
  - id: bottle_1
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.70, 0.07, 0]
  - id: bottle_2
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.70, -0.07, 0]
  - id: snack
    shape:
      type: prism
      height: 0.16
      footprint: [[-0.04, -0.03], [0.05, -0.02], [0.03, 0.04], [-0.03, 0.03]]
    pose: [0.83, 0.0, 90]
  - id: bottle_3
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.93, -0.09, 0]
target:
  shape: {type: cylinder, radius: 0.033, height: 0.12}
  pose: [0.98, 0.0, 0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
  jitter: 0.03
