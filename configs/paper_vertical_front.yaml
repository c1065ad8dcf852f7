# NSGA-II front of the paper's arm and task, but in a vertical plane: gravity 9.81 m/s^2 along
# -y (theta1 from the horizontal). No lower bound on W holds here (the arm's weight can do work).
robot:
  name: paper_vertical
  masses: [0.1, 0.1, 0.05]     # kg, the paper's
  lengths: [0.08, 0.07, 0.03]  # m
  gravity: 9.81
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
  population: 80
  generations: 60
  crossover: {name: sbx, probability: 0.9, eta: 15}
  mutation: {name: polynomial, probability: 1.0, eta: 20}
