# Universal Robots UR10 with a variable stiffness actuator in every joint.
# Numbers: torque limits 330 N m (base, shoulder), 150 N m (elbow), 56 N m (wrists); springs
# progressive, the rated torque at ~0.15 rad: 600 -> 3000 N m/rad base and shoulder,
# 300 -> 1500 elbow, 80 -> 400 wrists (the shoulder holds a gravity stiffness of 121 N m/rad).
# Motor inertia: larger rotors than the UR5's through ~101:1 gears, reflected.
urdf: example-robot-data:ur10
name: ur10-vsa
defaults:
  motor_inertia: 0.6
  link_damping: 0.5
  motor_damping: 0.2
  max_deflection: 0.2
  spring: {type: progressive, stiffness_min: 600.0, stiffness_max: 3000.0, deflection_scale: 0.06}
joints:
  elbow_joint:
    motor_inertia: 0.4
    spring: {type: progressive, stiffness_min: 300.0, stiffness_max: 1500.0, deflection_scale: 0.06}
  wrist_1_joint: &wrist
    motor_inertia: 0.1
    link_damping: 0.05
    motor_damping: 0.02
    spring: {type: progressive, stiffness_min: 80.0, stiffness_max: 400.0, deflection_scale: 0.06}
  wrist_2_joint: *wrist
  wrist_3_joint: *wrist
