# The paper's two scenarios, ten seeds, two surface discretizations: 40 points, each planned
# and its plan re-checked by the independent validator.
#
#   hierplan sweep examples/sweep_tumble_shelf.yaml --out out/sweep
#   hierplan sweep-report out/sweep
#
# The format is documented in docs/sweeps.md.
format: hierplan.sweep/1
name: tumble-shelf
scenarios:                      # files or folders, relative to this file, or a family
  - ../models/tumble.yaml
  - ../models/shelf.yaml
seeds: {from: 0, to: 9}         # the planner's seed: 0, 1, ..., 9
grid:                           # every combination of these values (omitted: the scenario's)
  surface_discretization: [12, 20]
  time_limit_s: 120
do: [plan, check]               # add simulate to execute each plan in the plant
