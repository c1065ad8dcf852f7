# CMA-ES on the paper-style family: 3 via points joined by straight segments with parabolic
# blends of a searched duration, as the GA config, for comparison of algorithms on one family.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: multisegment
  via_points: 3
  via_bounds: [-1.0, 2.0]
  blend_fractions: [0.005, 0.5]   # of T
algorithm:
  name: cmaes
  population: 16
  evaluations: 20000
  sigma0: 0.2
