# The paper's shelf (models/shelf.yaml) with its poses typed to 0.1 mm: the start floats 0.1 mm
# above the shelf board (the exact rest is y = 0.35), the goal sinks 0.1 mm into the table (the
# exact rest is y = 0.15). Both lie within the contact tolerance: they are projected.
name: shelf-off-by-a-tenth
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
start: [0.0, 0.3501, 0.0]
goal: [0.60, 0.1499, 0.0]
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
