# Unitree Z1 with variable stiffness actuators (the gripper joint locked).
# Numbers: Z1 joints deliver ~30 N m; progressive springs 80 -> 400 N m/rad on the shoulder
# and elbow (gravity stiffness at most 19 N m/rad), 30 -> 150 N m/rad on the wrist.
# Motor inertia: small quasi-direct-drive rotors through low ratios, reflected: 0.02-0.05.
urdf: example-robot-data:z1
name: z1-vsa
locked_joints: {jointGripper: 0.0}
defaults:
  motor_inertia: 0.05
  link_damping: 0.1
  motor_damping: 0.02
  max_deflection: 0.25
  spring: {type: progressive, stiffness_min: 80.0, stiffness_max: 400.0, deflection_scale: 0.06}
joints:
  joint4: &wrist
    motor_inertia: 0.02
    link_damping: 0.03
    spring: {type: progressive, stiffness_min: 30.0, stiffness_max: 150.0, deflection_scale: 0.06}
  joint5: *wrist
  joint6: *wrist
