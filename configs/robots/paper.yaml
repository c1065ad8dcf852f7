# The planar 3-link arm of Dumitriu et al. (2018), section 3: homogeneous bars.
name: paper
masses: [0.1, 0.1, 0.05]   # kg
lengths: [0.08, 0.07, 0.03]  # m
