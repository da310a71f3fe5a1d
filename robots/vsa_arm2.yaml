# A 2-DoF VSA arm on the scale of a DLR Hand Arm System shoulder/elbow pair (paper, Sec. 9).
# Springs: a measured-style curve family for sigma = 0 ... 0.175 rad (Fig. 5): stiffness at
# rest about 70, 130 and 250 N m/rad for sigma = 0, 0.0875, 0.175, hardening to 200-450
# N m/rad at the 0.2 rad end of the range; the elbow's springs are the same design scaled
# by 0.5. Motor inertia: a DLR FSJ-class drive reflected through its gear.
urdf: vsa_arm2.urdf
name: vsa-arm2
defaults:
  motor_inertia: 0.15
  link_damping: 0.05
  motor_damping: 0.02
  max_deflection: 0.25
  sigma: 0.0875
joints:
  shoulder:
    spring:
      type: table
      sigma: [0.0, 0.0875, 0.175]
      deflection: [0.0, 0.025, 0.05, 0.1, 0.15, 0.2]
      torque:
        - [0.0, 1.8, 4.0, 10.0, 19.0, 31.0]
        - [0.0, 3.3, 7.0, 16.0, 28.0, 44.0]
        - [0.0, 6.3, 13.0, 28.0, 45.0, 66.0]
  elbow:
    motor_inertia: 0.08
    spring:
      type: table
      sigma: [0.0, 0.0875, 0.175]
      deflection: [0.0, 0.025, 0.05, 0.1, 0.15, 0.2]
      torque:
        - [0.0, 0.9, 2.0, 5.0, 9.5, 15.5]
        - [0.0, 1.65, 3.5, 8.0, 14.0, 22.0]
        - [0.0, 3.15, 6.5, 14.0, 22.5, 33.0]
