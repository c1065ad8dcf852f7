# A planar 4-link arm in the horizontal plane carrying a 0.5 kg payload at its tip, with joint
# and torque limits. Links 1-3 are not homogeneous bars: their centres of mass sit nearer the
# joint (motors at the joints), with the inertias that go with it.
name: four_link_payload
masses: [2.0, 1.5, 0.8, 0.3]           # kg
lengths: [0.35, 0.30, 0.20, 0.10]      # m
com_offsets: [0.14, 0.12, 0.09, 0.05]  # m from each link's joint; null would be l/2
inertias: [0.025, 0.013, 0.0030, 0.00025]  # kg m^2 about each centre of mass
payload_mass: 0.5        # kg, a point mass at the tip
payload_inertia: 5.0e-4  # kg m^2 about the tip
gravity: 0.0             # horizontal plane
joint_limits_deg: [[-170, 170], [-150, 150], [-150, 150], [-120, 120]]
torque_limits: [1.0, 0.6, 0.3, 0.1]  # Nm, per joint: the lowest-work motions need more at joint 1
