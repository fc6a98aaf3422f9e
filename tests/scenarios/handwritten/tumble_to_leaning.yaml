# The tumble box from standing (typed 0.1 mm above the table) to leaning on the block's top-left
# corner at 45 degrees, typed to four decimals: a goal with two vertex contacts,
# {(table, v1, e2), (block, e1, v3)}.
name: tumble-to-leaning
gravity: 9.81
object:
  vertices: [[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]
  mass: 1.0
obstacles:
  - name: table
    vertices: [[-0.40, -0.05], [0.80, -0.05], [0.80, 0.0], [-0.40, 0.0]]
    friction: 0.5
  - name: block
    vertices: [[0.205, 0.0], [0.305, 0.0], [0.305, 0.04], [0.205, 0.04]]
    friction: 0.5
robot:
  fingers: 2
  friction: 0.8
  max_force: 20.0
start: [0.0, 0.1001, 0.0]
goal: [0.1791, 0.1273, -0.7854]
seeds:
  # Box in the corner of table and block (standing, right side against the block's left face).
  - - {obstacle: table, object: e0, fixed: e2}
    - {obstacle: block, object: e1, fixed: e3}
  # Box pivoting on its bottom-right corner, leaning on the block's top-left corner.
  - - {obstacle: table, object: v1, fixed: e2}
    - {obstacle: block, object: e1, fixed: v3}
  # Box lying on its right side on top of the block.
  - - {obstacle: block, object: e1, fixed: e2}
  # Box leaning on the block's top-right corner, its far corner on the table.
  - - {obstacle: table, object: v2, fixed: e2}
    - {obstacle: block, object: e1, fixed: v2}
  # Box lying on its right side on the table against the block's right face.
  - - {obstacle: table, object: e1, fixed: e2}
    - {obstacle: block, object: e0, fixed: e1}
planner:
  poses_per_state: 5
  surface_discretization: 12
  random_seed: 0
  time_limit_s: 600
  prehensile: false
