# Reproduce Table 1 of Dumitriu et al. (2018): the four techniques on the paper's task.
job: table1
robot: robots/paper.yaml
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0     # s
  steps: 2000        # dt = 0.01 s
table1:
  blend_duration: 0.64   # s, linear and bilinear rows (the paper does not state it)
  bilinear_midpoint_deg: [5.19, 94.35, -19.36]   # the paper's best manual draw (Fig. 13)
