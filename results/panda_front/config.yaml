name: panda_front
job: search
seed: 1
objectives:
- absolute_work
- peak_torque
robot:
  urdf: ../../configs/robots/panda.urdf
  base_link: panda_link0
  tip_link: panda_hand
  gravity:
  - 0.0
  - 0.0
  - -9.81
  payload_mass: 0.0
  payload_inertia: 0.0
  joint_limits: true
  velocity_limits: true
  torque_limits: true
  name: null
task:
  start_deg:
  - -50.0
  - 20.0
  - 0.0
  - -130.0
  - 0.0
  - 150.0
  - 45.0
  end_deg:
  - 50.0
  - 0.0
  - 0.0
  - -120.0
  - 0.0
  - 120.0
  - -45.0
  duration: 3.0
  steps: 300
family:
  name: dense
  via_points: null
  via_bounds:
  - -1.0
  - 2.0
  blend_duration: 0.64
  blend_bounds: null
  blend_fraction: null
  blend_fractions: null
  segment_weight_bounds: null
  swing: null
  min_phase_steps: null
  max_phase_fraction: null
  shape_bounds: null
  knots: null
  knot_budget: null
  end_density: null
  accel_swing: null
  jumps: null
algorithm:
  name: slp
  population: 100
  generations: 50
  evaluations: 100000
  batch_size: 200
  elites: 2
  selection:
    name: tournament
    probability: null
    eta: null
    gene_probability: null
    size: 3
    sigma: null
    alpha: null
  crossover:
    name: sbx
    probability: 0.9
    eta: 15.0
    gene_probability: null
    size: null
    sigma: null
    alpha: null
  mutation:
    name: polynomial
    probability: 1.0
    eta: 20.0
    gene_probability: null
    size: null
    sigma: null
    alpha: null
  torque_limit: null
  hypervolume_reference: null
  checkpoint_every: 5
  sigma0: 0.2
  restarts: 9
  peak_limits: null
  front_points: 8
  stage_steps: 25
table1:
  blend_duration: 0.64
  bilinear_midpoint_deg:
  - 0.0
  - 10.0
  - 0.0
  - -125.0
  - 0.0
  - 135.0
  - 0.0
refine_factor: 10
plots: true
