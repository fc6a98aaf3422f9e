# the box stands in a slot 0.5 mm taller than it: typed 0.2 mm above the table, it lies within
# the contact tolerance (1 mm) of both the table and the board above, and no pose touches both
name: corpus
object:
  vertices: [[-0.08, -0.10], [0.08, -0.10], [0.08, 0.10], [-0.08, 0.10]]
  mass: 1.0
obstacles:
  - name: table
    vertices: [[-0.40, -0.05], [0.80, -0.05], [0.80, 0.0], [-0.40, 0.0]]
    friction: 0.5
  - name: board
    vertices: [[-0.40, 0.2005], [0.10, 0.2005], [0.10, 0.25], [-0.40, 0.25]]
    friction: 0.5
robot:
  fingers: 2
  friction: 0.8
  max_force: 20.0
start: [0.0, 0.1002, 0.0]
goal: [0.50, 0.08, -1.5707963267948966]
