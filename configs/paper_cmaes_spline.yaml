# CMA-ES on the via-point spline family: a cubic spline path through 6 via points, each joint
# following it on its own ramp-cruise-ramp time law (per-joint start and stop timing).
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: spline              # defaults: 6 via points, swing 1 x the largest displacement
algorithm:
  name: cmaes
  population: 16
  evaluations: 200000
  sigma0: 0.15
