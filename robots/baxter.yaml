# Rethink Baxter, head and both arms (15 joints), grippers locked: a many-DoF case for the
# benchmarks. Baxter's arms are series elastic by design: torsion springs of ~843 N m/rad
# (shoulder, elbow) and ~250 N m/rad (wrist), linear here; the head pan is soft.
urdf: example-robot-data:baxter
name: baxter-sea
locked_joints:
  l_gripper_l_finger_joint: 0.0
  l_gripper_r_finger_joint: 0.0
  r_gripper_l_finger_joint: 0.0
  r_gripper_r_finger_joint: 0.0
defaults:
  motor_inertia: 0.3
  link_damping: 0.3
  motor_damping: 0.1
  max_deflection: 0.2
  spring: {type: linear, stiffness: 843.0}
joints:
  head_pan: {spring: {type: linear, stiffness: 50.0}, motor_inertia: 0.05}
  left_w0: &wrist {spring: {type: linear, stiffness: 250.0}, motor_inertia: 0.1}
  left_w1: *wrist
  left_w2: *wrist
  right_w0: *wrist
  right_w1: *wrist
  right_w2: *wrist
