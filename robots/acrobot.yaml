# Fig. 3: the acrobot. The shoulder has a stiff series spring; the elbow is passive (no
# motor, no spring). Condition (7) fails: nothing holds the elbow against gravity, so for
# a given motor position the link position is not unique (the paper: such a system can be
# stabilised upright through inertial coupling, but not by shaping the potential energy).
urdf: acrobot.urdf
name: acrobot
defaults:
  motor_inertia: 0.1
  link_damping: 0.01
  max_deflection: 1.0
  spring: {type: linear, stiffness: 200.0}
joints:
  elbow: {spring: {type: passive}}
