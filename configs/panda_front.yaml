# The Franka Emika Panda (configs/robots/panda.urdf, 7 joints, base panda_link0, tip the hand)
# moving a part from a pick to a place posture: the front of total work against peak torque,
# by the method of paper_spline_front.yaml and ur5_front.yaml (the dense spline family,
# sequential linear programming), with gravity and every limit of the file: joint positions,
# speeds (2.175 rad/s and up) and efforts.
# Both postures hold the hand pointing down, 54 cm out: the pick with the hand 20 cm above the
# base's floor, the place on a shelf 22 cm higher after a 100 deg turn of joint 1 and a
# 90 deg turn of the part (joint 7); joints 3 and 5, the redundant ones, start and end at 0.
robot:
  urdf: robots/panda.urdf
  base_link: panda_link0
  tip_link: panda_hand
  gravity: [0.0, 0.0, -9.81]
seed: 1
task:
  start_deg: [-50, 20, 0, -130, 0, 150, 45]
  end_deg: [50, 0, 0, -120, 0, 120, -45]
  duration: 3.0
  steps: 300
family:
  name: dense               # defaults: 24 interior knots, 8x denser at the ends
algorithm:
  name: slp
  front_points: 8           # the sweeps' widest step in peak, (P_W / P_min)^(1/8), and 7 anchors
  stage_steps: 25           # linear programs per stage at most (a limit stage ends once it stalls)
  evaluations: 100000       # all stages together
