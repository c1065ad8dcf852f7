# NSGA-II front (total work against peak torque) of a 2-link arm in the horizontal plane.
robot: robots/two_link.yaml
seed: 1
task:
  start_deg: [-45, 110]
  end_deg: [60, 30]
  duration: 2.0
  steps: 400                   # dt = 5 ms
family:
  name: multisegment
  via_points: 2
  via_bounds: [-1.0, 2.0]
  blend_fractions: [0.005, 0.5]   # of T; the grid's 10 time steps where 0.005 T is shorter
algorithm:
  name: nsga2
  population: 60
  generations: 60
  crossover: {name: sbx, probability: 0.9, eta: 15}
  mutation: {name: polynomial, probability: 1.0, eta: 20}
