format: tamp-scene/1
name: narrow-fridge
description: "a fridge shelf 36 cm wide and 30 cm deep: two bottles and a carton in front of a small jar"
robot: ario
workspace:
  min: [0.635, -0.18, 0.93]
  max: [0.935, 0.18, 1.25]
  voxel: 0.01
objects:
  - id: bottle_1
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.70, 0.065, 0]
  - id: carton
    shape: {type: box, size: [0.07, 0.07, 0.22]}
    pose: [0.71, -0.065, 0]
  - id: bottle_2
    shape: {type: cylinder, radius: 0.033, height: 0.22}
    pose: [0.81, 0.0, 0]
target:
  shape: {type: cylinder, radius: 0.025, height: 0.10}
  pose: [0.885, 0.01, 0]
placement:
  gap: [0.03, 0.05]
  target_hidden: true
  jitter: 0.03
