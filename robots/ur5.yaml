# Universal Robots UR5 with a variable stiffness actuator in every joint.
# Numbers: UR5 joint torque limits are 150 N m (base, shoulder, elbow) and 28 N m (wrists);
# springs are sized so the rated torque deflects them ~0.1-0.2 rad, like a DLR FSJ-class
# VSA: progressive 300 -> 1500 N m/rad proximal, 50 -> 300 N m/rad at the wrists. Motor
# inertia: ~3e-5 kg m^2 rotors through ~101:1 harmonic drives, reflected (x ratio^2).
urdf: example-robot-data:ur5
name: ur5-vsa
defaults:
  motor_inertia: 0.3
  link_damping: 0.3
  motor_damping: 0.1
  max_deflection: 0.2
  spring: {type: progressive, stiffness_min: 300.0, stiffness_max: 1500.0, deflection_scale: 0.06}
joints:
  wrist_1_joint: &wrist
    motor_inertia: 0.05
    link_damping: 0.05
    motor_damping: 0.02
    spring: {type: progressive, stiffness_min: 50.0, stiffness_max: 300.0, deflection_scale: 0.06}
  wrist_2_joint: *wrist
  wrist_3_joint: *wrist
