# Franka Emika Panda with a variable stiffness actuator in every joint.
#
# Where the numbers come from:
# - Springs: progressive (hardening) VSA curves like the DLR FSJ / Hand Arm System joints
#   (Fig. 5 of the paper): about 100-150 N m/rad at rest for the 87 N m shoulder and elbow
#   joints, stiffening to 800 N m/rad; the 12 N m wrist joints about a quarter of that.
#   The softest spring stays well above the gravity stiffness of each joint (vsa-pin check).
# - Motor inertia: rotor inertia of a Panda-class drive (~5e-5 kg m^2) times the gear
#   ratio squared (~100^2), reflected to the joint: 0.5 kg m^2 proximal, 0.15 kg m^2 distal.
# - Damping: light viscous friction of a harmonic-drive joint.
# - max_deflection: the mechanical range of a DLR FSJ-type spring, about +-0.2 rad.
urdf: example-robot-data:panda
name: panda-vsa
locked_joints:
  panda_finger_joint1: 0.0
  panda_finger_joint2: 0.0
defaults:
  motor_inertia: 0.5
  link_damping: 0.2
  motor_damping: 0.1
  max_deflection: 0.2
  spring: {type: progressive, stiffness_min: 150.0, stiffness_max: 800.0, deflection_scale: 0.06}
joints:
  panda_joint5: &wrist
    motor_inertia: 0.15
    link_damping: 0.05
    motor_damping: 0.05
    spring: {type: progressive, stiffness_min: 40.0, stiffness_max: 200.0, deflection_scale: 0.06}
  panda_joint6: *wrist
  panda_joint7: *wrist
