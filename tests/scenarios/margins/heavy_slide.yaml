# A box too heavy for two fingers to push: sliding it on the table (friction 0.5) takes
# 0.5 * 49.05 N = 24.5 N of friction to overcome; two fingers of 10 N (friction 0.8) on its left
# face, lifting it a little, give at most 20 cos a + 10 sin a <= 22.4 N; three do.
name: heavy-slide
description: >-
  A 0.1 m box of 5 kg pushed 0.06 m to the right along a table of friction 0.5 by three
  fingers of 10 N, without grasping.
gravity: 9.81
object:
  vertices: [[-0.05, -0.05], [0.05, -0.05], [0.05, 0.05], [-0.05, 0.05]]
  mass: 5.0
obstacles:
  - name: table
    vertices: [[-0.2, -0.1], [0.4, -0.1], [0.4, 0.0], [-0.2, 0.0]]
    friction: 0.5
robot:
  fingers: 3
  friction: 0.8
  max_force: 10.0
start: [0.0, 0.05, 0.0]
goal: [0.06, 0.05, 0.0]
planner:
  random_seed: 0
  poses_per_state: 2
  prehensile: false
