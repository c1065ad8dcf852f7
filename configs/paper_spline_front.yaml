# The trade-off of work against peak torque with the dense spline family: a CMA-ES constraint
# sweep (minimise W with peak torque <= each limit, loosest first, each stage warm-started from
# the last); the front is the non-dominated set of every evaluation.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense
algorithm:
  name: cmaes
  population: 16
  evaluations: 400000       # split equally over the stages
  sigma0: 0.003
  peak_limits: [1.0e-4, 4.0e-5, 2.0e-5]   # Nm
