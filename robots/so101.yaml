# SO-101 (a low-cost 3D-printed arm, STS3215 servos) with series elastic joints, fixed base,
# the gripper locked. Numbers: the servos give ~3 N m; a printed compliant coupling of
# ~10 N m/rad proximal and 4 N m/rad distal (gravity stiffness at most 0.9 N m/rad);
# rotor inertia ~1e-7 kg m^2 through ~345:1, reflected: ~0.01 kg m^2.
urdf: example-robot-data:so101
name: so101-sea
locked_joints: {gripper: 0.0}
defaults:
  motor_inertia: 0.01
  link_damping: 0.01
  motor_damping: 0.005
  max_deflection: 0.4
  spring: {type: linear, stiffness: 10.0}
joints:
  wrist_flex: {spring: {type: linear, stiffness: 4.0}, motor_inertia: 0.005}
  wrist_roll: {spring: {type: linear, stiffness: 4.0}, motor_inertia: 0.005}
