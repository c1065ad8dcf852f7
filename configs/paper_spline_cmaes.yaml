# CMA-ES on the dense spline family (each joint a cubic spline of its knot accelerations, knots
# crowded at both ends of the motion), polished at the end by slp's linear programs: the
# near-optimal low-work motion of the paper's task, a short push, a torque-free coast along a
# curved path and a short stop.
# `search bound configs/paper_spline_cmaes.yaml` gives the floor it is measured against.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense               # 8x denser at the ends (the default): the push and stop are short
  knots: 32                 # interior knots per joint (default 24), accelerations free to jump
  jumps: true               # at them: as slp's single objective (paper_spline_slp.yaml); with
                            # the defaults the 4-link example of tests/data/optima ends at
                            # 1.07x the collocation optimum, with these 1.011x
algorithm:
  name: cmaes
  population: 16            # the first restart's lambda; IPOP doubles it at each restart
  evaluations: 200000
  sigma0: 0.003             # fraction of each gene's range: knot accelerations act locally
  polish: 0.1               # the last tenth of the budget at most for slp's lowest-work stage
                            # from CMA-ES's best motion and from the geodesic start (it ends
                            # once converged): CMA-ES alone crawls in its last percent, and on
                            # an arm with torque limits its start far outside them can hold it
                            # (the 4-link example: 1.51x the optimum alone, 1.011x polished)
