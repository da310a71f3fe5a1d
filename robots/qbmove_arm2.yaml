# A 2-DoF arm with qbmove-like antagonistic joints: in each joint two motors pull on the link
# through one exponential spring each, and the stiffness is their co-contraction.
# The links are those of robots/vsa_arm2.yaml.
#
# Where the numbers come from:
# - Springs: each motor's spring k sinh(a phi), the shape of a qbmove's nonlinear elastic
#   element; the pair's link torque is 2k cosh(a sigma) sinh(a phi) at sigma = (theta_a - theta_b)/2,
#   so the stiffness at rest 2ka cosh(a sigma) runs from 60 N m/rad (sigma = 0) to 600 N m/rad
#   (sigma = 0.3 rad) at the shoulder (k = 3 N m, a = 10 /rad), half that at the elbow.
# - Motors: half the inertia of vsa_arm2's single drive each (0.075 and 0.04 kg m^2), so the
#   pair's mean moves like that drive; each holds the preload with k sinh(a sigma)
#   (27 N m at the shoulder at sigma = 0.25 rad) within its 40 N m (elbow 20 N m).
# - range: each motor within +-3.5 rad, with the default compliant stops; each spring stretches
#   at most max_deflection = 0.3 rad, which bounds sigma to [-0.3, 0.3] rad.
urdf: vsa_arm2.urdf
name: qbmove-arm2
defaults:
  link_damping: 0.05
  motor_damping: 0.02
  max_deflection: 0.3
  sigma: 0.1
joints:
  shoulder:
    motor_inertia: 0.15
    max_motor_torque: 40.0
    spring: {type: antagonistic, torque_scale: 3.0, rate: 10.0}
    pair: {range: [-3.5, 3.5]}
  elbow:
    motor_inertia: 0.08
    max_motor_torque: 20.0
    spring: {type: antagonistic, torque_scale: 1.5, rate: 10.0}
    pair: {range: [-3.5, 3.5]}
