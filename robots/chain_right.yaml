# Fig. 2 (right): the same two masses, but only the first is driven. The second mass hangs
# on a spring anchored to the first (motor: false), so (7) holds (every spring stiffens the
# link side) while (8) fails: theta cannot move that spring, and q2 cannot be placed
# independently of q1 by the inputs.
urdf: chain.urdf
name: chain-right
defaults:
  motor_inertia: 0.5
  link_damping: 1.0
  motor_damping: 0.5
  max_deflection: 0.3
  spring: {type: linear, stiffness: 500.0}
joints:
  slide2: {motor: false}
