# Franka Emika Panda with an FSJ-like variable stiffness actuator in every joint: a position
# motor and a stiffness motor that moves the mechanism's preload sigma.
#
# Where the numbers come from:
# - Mechanism: two exponential springs preloaded by sigma (the antagonistic family), as in
#   the DLR FSJ's cam-and-roller springs: stiffness at rest 2ka cosh(a sigma), from 160 N m/rad
#   at sigma = 0 to 600 N m/rad at sigma = 0.25 rad on the 87 N m joints (k = 10 N m,
#   a = 8 /rad); the 12 N m wrist joints about a third of that (k = 3 N m).
# - Position motors: a Panda-class drive reflected to the joint, 0.5 kg m^2 proximal,
#   0.15 kg m^2 distal, as robots/panda.yaml.
# - Stiffness motors: a smaller drive on a spindle, reflected B_sigma = 0.05 kg m^2 proximal,
#   0.02 kg m^2 distal, with damping 1.0 / 0.3 N m s/rad and no Coulomb friction. Lighter or
#   frictional stiffness motors make the equations stiff (the adaptive plant takes more steps).
#   Torque limit 150 N m proximal, 50 N m distal: above the largest reaction
#   2k sinh(a sigma) cosh(a phi) of the range at the deflections of a held pose.
# - sigma: 0.1 rad at start, range [0.0, 0.3] rad with the default compliant stops.
urdf: example-robot-data:panda
name: panda-fsj
locked_joints:
  panda_finger_joint1: 0.0
  panda_finger_joint2: 0.0
defaults:
  motor_inertia: 0.5
  link_damping: 0.2
  motor_damping: 0.1
  max_deflection: 0.3
  sigma: 0.1
  spring: {type: antagonistic, torque_scale: 10.0, rate: 8.0}
  stiffness_motor:
    motor_inertia: 0.05
    motor_damping: 1.0
    max_motor_torque: 150.0
    range: [0.0, 0.3]
joints:
  panda_joint5: &wrist
    motor_inertia: 0.15
    link_damping: 0.05
    motor_damping: 0.05
    spring: {type: antagonistic, torque_scale: 3.0, rate: 8.0}
    stiffness_motor: {motor_inertia: 0.02, motor_damping: 0.3, max_motor_torque: 50.0}
  panda_joint6: *wrist
  panda_joint7: *wrist
