# Fig. 1 with k = 3 N m/rad < m g l = 4.905 N m: condition (7) fails: for some θ the
# pendulum has several equilibria (upright it falls over), so q̄(θ) is not a function.
urdf: pendulum.urdf
name: pendulum-soft
defaults:
  motor_inertia: 0.05
  link_damping: 0.01
  motor_damping: 0.0
  max_deflection: 3.2
  spring: {type: linear, stiffness: 3.0}
