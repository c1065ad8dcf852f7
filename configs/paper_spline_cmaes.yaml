# CMA-ES on the dense spline family (each joint a C2 cubic spline of its knot accelerations,
# knots crowded at both ends of the motion): the near-optimal low-work motion of the paper's
# task, a short push, a torque-free coast along a curved path and a short stop.
# `search bound configs/paper_spline_cmaes.yaml` gives the floor it is measured against.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense               # defaults: 24 interior knots, 8x denser at the ends, phases >= 10 steps
algorithm:
  name: cmaes
  population: 16            # the first restart's lambda; IPOP doubles it at each restart
  evaluations: 200000
  sigma0: 0.003             # fraction of each gene's range: knot accelerations act locally
