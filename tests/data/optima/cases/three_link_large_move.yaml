# A held-out case of tests/front_vs_optima.py: only its robot and task are read (the front
# config's family and algorithm replace the rest). Reference: tests/collocation.py on this file.
robot:
  name: three_link_large_move
  masses: [0.6, 0.4, 0.2]
  lengths: [0.25, 0.2, 0.12]
  gravity: 0.0
seed: 1
task:
  start_deg: [10, -40, 60]
  end_deg: [120, 30, -30]
  duration: 5.0
  steps: 1000
family:
  name: dense
algorithm:
  name: slp
  evaluations: 1000
