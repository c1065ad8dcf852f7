# A held-out case of tests/front_vs_optima.py: only its robot and task are read (the front
# config's family and algorithm replace the rest). Reference: tests/collocation.py on this file.
robot:
  name: two_link_vertical
  masses: [1.2, 0.8]
  lengths: [0.30, 0.25]
  gravity: 9.81
seed: 1
task:
  start_deg: [-80, 20]
  end_deg: [30, 40]
  duration: 1.5
  steps: 300
family:
  name: dense
algorithm:
  name: slp
  evaluations: 1000
