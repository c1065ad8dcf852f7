# NSGA-II as configs/paper_nsga2.yaml, on the paper's arm with per-joint torque limits that bind:
# no solution of the unconstrained front keeps |Gamma_2| <= 2.2e-5 Nm (its lowest is 2.3e-5) and
# few keep |Gamma_3| <= 3.0e-6 Nm, so the front moves to more work; a genome over any limit is
# infeasible. The limits are the robot's: another robot brings its own (or none).
robot:
  name: paper_torque_limited
  masses: [0.1, 0.1, 0.05]     # kg, the paper's
  lengths: [0.08, 0.07, 0.03]  # m
  torque_limits: [5.0e-5, 2.2e-5, 3.0e-6]   # Nm, on max_t |Gamma_i|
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
  name: nsga2
  population: 100
  generations: 150
  crossover: {name: sbx, probability: 0.9, eta: 15}
  mutation: {name: polynomial, probability: 1.0, eta: 20}
