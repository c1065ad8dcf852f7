# NSGA-II as configs/paper_nsga2.yaml, under per-joint torque limits that bind: no solution of the
# unconstrained front keeps |Gamma_2| <= 2.2e-5 Nm (its lowest is 2.3e-5) and few keep
# |Gamma_3| <= 3.0e-6 Nm, so the front moves to more work; a genome over any limit is infeasible.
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
  blend_bounds: [0.1, 10.0]    # s
algorithm:
  name: nsga2
  population: 100
  generations: 150
  crossover: {name: sbx, probability: 0.9, eta: 15}
  mutation: {name: polynomial, probability: 1.0, eta: 20}
  torque_limit: [5.0e-5, 2.2e-5, 3.0e-6]    # per-joint |Gamma_i| limits in Nm
  hypervolume_reference: [1.25e-4, 4.5e-4]   # (W in J, peak torque in Nm), as the other configs
