# A Panda with one joint of every spring type (tests of the vectorised spring bank).
urdf: example-robot-data:panda
locked_joints: {panda_finger_joint1: 0.0, panda_finger_joint2: 0.0}
defaults:
  motor_inertia: 0.3
  link_damping: 0.3
  motor_damping: 0.0
  max_deflection: 0.3
  spring: {type: progressive, stiffness_min: 150.0, stiffness_max: 800.0, deflection_scale: 0.05}
joints:
  panda_joint3: {spring: {type: progressive, stiffness_min: [[0.0, 120.0], [0.2, 300.0]], stiffness_max: 900.0, deflection_scale: 0.04}, sigma: 0.05}
  panda_joint5: {spring: {type: linear, stiffness: 300.0}}
  panda_joint6: {sigma: 0.1, spring: {type: antagonistic, torque_scale: 6.0, rate: 7.0}}
  panda_joint7:
    sigma: 0.05
    spring:
      type: table
      sigma: [0.0, 0.1]
      deflection: [0.0, 0.05, 0.1, 0.2]
      torque: [[0.0, 6.0, 14.0, 40.0], [0.0, 10.0, 22.0, 60.0]]
