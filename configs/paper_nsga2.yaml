# NSGA-II on (total work, peak torque) over 3 via points and the blend duration, paper's task.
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
  blend_fractions: [0.005, 0.5]   # of T; up to T/2, where a single segment is the paper's a+a-
algorithm:
  name: nsga2
  population: 100
  generations: 150
  crossover: {name: sbx, probability: 0.9, eta: 15}
  mutation: {name: polynomial, probability: 1.0, eta: 20}
