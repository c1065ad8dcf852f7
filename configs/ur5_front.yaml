# The UR5 (configs/robots/ur5.urdf) moving a part from a pick to a place posture: the front of
# total work against peak torque, by the method of paper_spline_front.yaml (the dense spline
# family, sequential linear programming), with gravity and the file's joint and effort limits.
# Both postures hold the tool pointing down: the pick 52 cm out, its flange 3.5 cm above the
# base's floor (a part on the table the arm stands on), the place 49 cm out on a shelf 33 cm
# higher, after a 110 deg turn of the base and a 45 deg turn of the part; the shoulder and the
# elbow lift the part on the way, as the search finds best.
# Every limit of the file is a constraint: joint positions, speeds (3.15 rad/s and up) and
# efforts.
robot:
  urdf: robots/ur5.urdf
  tip_link: tool0
  gravity: [0.0, 0.0, -9.81]
seed: 1
task:
  start_deg: [-30, -60, 120, -150, -90, 0]
  end_deg: [80, -90, 100, -100, -90, 45]
  duration: 3.0
  steps: 300
family:
  name: dense               # defaults: 24 interior knots, 8x denser at the ends
algorithm:
  name: slp
  front_points: 8           # the sweeps' widest step in peak, (P_W / P_min)^(1/8), and 7 anchors
  stage_steps: 25           # linear programs per stage at most (a limit stage ends once it stalls)
  evaluations: 100000       # all stages together
