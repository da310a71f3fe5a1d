# Fig. 2 (left): a spring-mass chain. Each mass is tied to its motor by a spring of
# 500 N/m (the second one relative to the first mass). Gravity on point masses gives no
# gravity stiffness, so (7) holds with alpha1 = the springs' stiffness, and K, the coupling
# of (63), is diagonal and nonsingular: (8) holds, every q is reachable. Fig. 2 (right) is
# chain_right.yaml.
urdf: chain.urdf
name: chain
defaults:
  motor_inertia: 0.5
  link_damping: 1.0
  motor_damping: 0.5
  max_deflection: 0.3
  spring: {type: linear, stiffness: 500.0}
