# an alias inside the node it names: the start would contain itself
name: corpus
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
start: &s [0.0, 0.10, *s]
goal: [0.50, 0.08, -1.5707963267948966]
