# Slide a box 44 cm along a table (friction 0.46) with one finger: a push on the left face
# needs less force than one on the top face near its left corner, which drags the box by the
# finger's friction and keeps its force on the edge of the finger's friction cone.
name: slide-top-or-side
description: >-
  A 0.08 m box (1.3 kg) pushed 0.44 m to the right along a table of friction 0.46, without
  grasping.
gravity: 9.81
object:
  vertices: [[-0.04, -0.04], [0.04, -0.04], [0.04, 0.04], [-0.04, 0.04]]
  mass: 1.3
obstacles:
  - name: table
    vertices: [[-0.15, -0.05], [0.6, -0.05], [0.6, 0.0], [-0.15, 0.0]]
    friction: 0.46
robot:
  fingers: 1
  friction: 0.98
  max_force: 39.0
start: [0.0, 0.04, 0.0]
goal: [0.44, 0.04, 0.0]
planner:
  random_seed: 0
  prehensile: false
