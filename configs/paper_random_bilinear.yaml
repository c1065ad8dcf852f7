# The paper's proposal automated: random bilinear midpoints drawn as in eq. 9 (fractions in
# [0, 1] of each joint's displacement), 20 per batch; row 1 of convergence.csv is the paper's
# ~20 manual draws, the last row 2000 draws.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: bilinear
  via_bounds: [0.0, 1.0]
  blend_fraction: 0.032   # of T: on the paper's task the Table 1 reproduction's blend
algorithm:
  name: random
  evaluations: 2000
  batch_size: 20
