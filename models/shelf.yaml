# Paper Fig. 10: slide a flat box out of a slippery shelf, grasp it and place it on a table.
name: shelf
description: >-
  A 0.25 m x 0.10 m box lies on a slippery shelf board against the shelf's back wall; an upper
  board covers the left 29% of its top with a 5 mm gap, so it cannot be grasped in place. The
  goal is the box resting on a separate, lower table to the right.
gravity: 9.81
object:
  vertices: [[-0.125, -0.05], [0.125, -0.05], [0.125, 0.05], [-0.125, 0.05]]
  mass: 0.5
obstacles:
  - name: shelf
    vertices: [[-0.125, 0.28], [0.10, 0.28], [0.10, 0.30], [-0.125, 0.30]]
    friction: 0.2
  - name: upper
    vertices: [[-0.125, 0.405], [-0.0525, 0.405], [-0.0525, 0.425], [-0.125, 0.425]]
    friction: 0.2
  - name: wall
    vertices: [[-0.145, 0.28], [-0.125, 0.28], [-0.125, 0.45], [-0.145, 0.45]]
    friction: 0.2
  - name: table
    vertices: [[0.35, 0.05], [0.85, 0.05], [0.85, 0.10], [0.35, 0.10]]
    friction: 0.5
robot:
  fingers: 2
  friction: 0.8
  max_force: 10.0
start: [0.0, 0.35, 0.0]
goal: [0.60, 0.15, 0.0]
seeds:
  # Box in the corner of the shelf board and the back wall (the start).
  - - {obstacle: shelf, object: e0, fixed: e2}
    - {obstacle: wall, object: e3, fixed: e1}
  # Box lying on the table.
  - - {obstacle: table, object: e0, fixed: e2}
planner:
  poses_per_state: 5
  surface_discretization: 12
  random_seed: 0
  time_limit_s: 600
  prehensile: true
