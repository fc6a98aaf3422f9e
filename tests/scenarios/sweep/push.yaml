# A small box pushed 10 cm along a table: plans in well under a second (the sweep tests).
name: push
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
  mass: 0.5
obstacles:
  - name: table
    vertices: [[-0.5, -0.05], [0.5, -0.05], [0.5, 0.0], [-0.5, 0.0]]
    friction: 0.4
robot:
  fingers: 2
  friction: 0.8
  max_force: 20.0
start: [0.0, 0.05, 0.0]
goal: [0.1, 0.05, 0.0]
planner:
  poses_per_state: 2
  surface_discretization: 8
  random_seed: 0
  time_limit_s: 60
  prehensile: false
