# NSGA-II front of a 4-link arm with a 0.5 kg payload, joint limits and torque limits (the
# robot's), in the horizontal plane.
robot: robots/four_link_payload.yaml
seed: 1
task:
  start_deg: [-30, 60, 30, -20]
  end_deg: [90, -30, 40, 20]
  duration: 3.0
  steps: 600                   # dt = 5 ms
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
