# The trade-off of work against peak torque with the dense spline family, by sequential linear
# programming (slp): first the task's lowest-work and lowest-peak motions, then peak limits placed
# between those two (and in the widest gaps of the front they leave), each stage minimising W
# under its limit, warm-started from the best motion found within it. Nothing in the method's
# settings has a unit: the limits come from the task's own extreme motions, so the config works
# on any arm and task with only `robot` and `task` changed.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense               # defaults: 24 interior knots, 8x denser at the ends
algorithm:
  name: slp
  front_points: 8           # limits between the two extreme motions; gaps get up to 3x more
  stage_steps: 25           # linear programs per stage at most
  evaluations: 100000       # all stages together (a program costs D + 1 = 79 evaluations)
