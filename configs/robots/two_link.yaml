# A planar 2-link arm in the horizontal plane (a SCARA-like shoulder and elbow): homogeneous bars.
name: two_link
masses: [1.2, 0.8]      # kg
lengths: [0.30, 0.25]   # m
