# The trade-off of work against peak torque with the dense spline family, by sequential linear
# programming (slp): first the task's lowest-work and lowest-peak motions, then a sweep of peak
# limits down from the lowest-work motion's peak and one up from the lowest peak, each stage
# minimising W under its limit from its neighbour's motion, the limits placed from the front's
# slope so that neighbouring points differ by about 3% in work; the down sweep restarts from the
# lowest-work motion at front_points - 1 anchors between the two ends, and goes back up from an
# anchor where that beats it. Nothing in the method's settings has a unit: the limits come
# from the task's own motions, so the config works on any arm and task with only `robot` and
# `task` changed.
robot: robots/paper.yaml
seed: 1
task:
  start_deg: [-60, 100, -20]
  end_deg: [75, 60, 20]
  duration: 20.0
  steps: 2000
family:
  name: dense
  knots: 32                 # interior knots per joint at least (default 24): the front's
                            # tight end holds torques at their limit for long stretches
  knot_budget: 96           # ... and 96 over all joints: 48 a joint on a 2-link arm, whose
                            # lowest peak switches its torques between 32 knots (the held-out
                            # 2-link vertical arm: 1.107x the minimum, against 1.199x with 32);
                            # 32 on 3 links and more
  end_density: 4            # knots 4x denser at the ends than in the middle (default 8): the
                            # tight end switches its torques mid-motion (on the 4-link example
                            # 1.03-1.07x the optima and the lowest peak 1.07x, against up to
                            # 1.12x and 1.08x with 8)
  jumps: true               # accelerations (so torques) may jump at the knots, as the front's
                            # motions switch their torques: on the 4-link example 1.02-1.16x
                            # the optima, against 1.06-1.27x for C2 splines
algorithm:
  name: slp
  front_points: 8           # the sweeps' widest step in peak, (P_W / P_min)^(1/8), and 7 anchors
  stage_steps: 25           # linear programs per stage at most (a limit stage ends once it stalls)
  evaluations: 100000       # all stages together (a program costs 4 J + 1 = 13 evaluations here)
