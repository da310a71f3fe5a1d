<?xml version="1.0"?>
<!-- A 2-DoF arm in a vertical plane on the scale of a DLR Hand Arm System shoulder/elbow
     pair: 0.5 m upper arm (4 kg), 0.45 m forearm (2 kg) with a 1 kg hand. q = 0 hangs
     down; both joints turn about y. Used by the Fig. 6 and Fig. 7 examples. The collision shapes
     (shorter than the links, so that they never touch each other at the elbow) meet the
     environment in the collision example. -->
<robot name="vsa_arm2">
  <link name="base">
    <visual><geometry><box size="0.12 0.12 0.12"/></geometry>
      <material name="grey"><color rgba="0.45 0.45 0.5 1"/></material></visual>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.25"/>
      <mass value="4.0"/>
      <inertia ixx="0.085" ixy="0" ixz="0" iyy="0.085" iyz="0" izz="0.004"/>
    </inertial>
    <visual><origin xyz="0 0 -0.25"/><geometry><cylinder radius="0.045" length="0.5"/></geometry>
      <material name="blue"><color rgba="0.25 0.45 0.8 1"/></material></visual>
    <collision><origin xyz="0 0 -0.25"/><geometry><cylinder radius="0.045" length="0.4"/></geometry></collision>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.3"/>
      <mass value="3.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.002"/>
    </inertial>
    <visual><origin xyz="0 0 -0.225"/><geometry><cylinder radius="0.035" length="0.45"/></geometry>
      <material name="blue"><color rgba="0.25 0.45 0.8 1"/></material></visual>
    <visual><origin xyz="0 0 -0.45"/><geometry><sphere radius="0.05"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
    <collision><origin xyz="0 0 -0.2"/><geometry><cylinder radius="0.035" length="0.3"/></geometry></collision>
    <collision><origin xyz="0 0 -0.45"/><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper_arm"/><axis xyz="0 1 0"/>
    <limit lower="-3.3" upper="3.3" effort="100" velocity="3"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2.6" upper="2.6" effort="50" velocity="3"/>
  </joint>
</robot>
