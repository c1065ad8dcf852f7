# A held-out case of tests/front_vs_optima.py (seventh session): only its robot and task are read
# (the front config's family and algorithm replace the rest). Reference: tests/collocation.py on
# this file.
robot:
  name: three_link_vertical
  masses: [1.0, 0.7, 0.4]
  lengths: [0.30, 0.25, 0.15]
  gravity: 9.81
seed: 1
task:
  start_deg: [-70, 40, 10]
  end_deg: [45, 20, -30]
  duration: 2.0
  steps: 400
family:
  name: dense
algorithm:
  name: slp
  evaluations: 1000
