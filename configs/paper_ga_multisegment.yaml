# GA on total work over 3 via points with a searched blend duration, on the paper's task.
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
  via_bounds: [-1.0, 2.0]      # fractions of each joint's displacement: may swing past both ends
  blend_fractions: [0.005, 0.5]   # of T; at least 10 time steps, so forward differences
                                  # resolve the blends
algorithm:
  name: ga
  population: 100
  generations: 150
  elites: 2
  selection: {name: tournament, size: 3}
  crossover: {name: sbx, probability: 0.9, eta: 5}    # eta 5: wider children; escapes the
                                                       # local optima eta 15 sticks in (1 seed in 5)
  mutation: {name: polynomial, probability: 1.0, eta: 20}
