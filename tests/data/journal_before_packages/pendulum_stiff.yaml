# Fig. 1 with k = 10 N m/rad > m g l = 4.905 N m: condition (7) holds, q̄(θ) is unique.
urdf: pendulum.urdf
name: pendulum-stiff
defaults:
  motor_inertia: 0.05
  link_damping: 0.01
  motor_damping: 0.0
  max_deflection: 3.2
  spring: {type: linear, stiffness: 10.0}
