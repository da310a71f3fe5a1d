# Kinova Jaco2 (6-DoF, j2s6s200) as series elastic actuators: linear springs.
# Numbers: Jaco2 actuators have joint torque sensors and 40/80/40 N m (large) and
# 20 N m (small) torque ratings; an SEA of that size has a spring of a few hundred N m/rad:
# 200/400/200 N m/rad proximal, 60 N m/rad distal (the gravity stiffness is at most 21).
# Joints 1, 4 and 6 are continuous: here they are plain angles like the others.
urdf: example-robot-data:kinova
name: kinova-sea
defaults:
  motor_inertia: 0.08
  link_damping: 0.1
  motor_damping: 0.05
  max_deflection: 0.3
  spring: {type: linear, stiffness: 60.0}
joints:
  j2s6s200_joint_1: {spring: {type: linear, stiffness: 200.0}}
  j2s6s200_joint_2: {spring: {type: linear, stiffness: 400.0}, motor_inertia: 0.15}
  j2s6s200_joint_3: {spring: {type: linear, stiffness: 200.0}}
