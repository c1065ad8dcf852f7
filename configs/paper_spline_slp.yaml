# The lowest-work motion of the paper's task with the dense spline family, by sequential linear
# programming (slp with no front points): a short push, a torque-free coast and a short stop,
# within a few percent of the physical floor (`search bound configs/paper_spline_slp.yaml`).
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense               # 32 interior knots, 8x denser at the ends (the default: the push and
  knots: 32                 # the stop are short), accelerations free to jump at them (on the
  jumps: true               # 4-link example 1.015x the collocation optimum in 14 s, against
                            # 1.097x with the defaults)
algorithm:
  name: slp
  front_points: 0           # the lowest work alone
  stage_steps: 60
  evaluations: 20000
