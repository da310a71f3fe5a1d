<?xml version="1.0"?>
<!-- Fig. 3 of the paper: the acrobot, two 1 m links (1 kg each, at their middle), q = 0
     hanging down; the shoulder is actuated (through a spring), the elbow moves freely. -->
<robot name="acrobot">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.5"/><mass value="1.0"/>
      <inertia ixx="0.083" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.5"/><geometry><box size="0.04 0.04 1.0"/></geometry>
      <material name="steel"><color rgba="0.7 0.7 0.75 1"/></material></visual>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 -0.5"/><mass value="1.0"/>
      <inertia ixx="0.083" ixy="0" ixz="0" iyy="0.083" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.5"/><geometry><box size="0.04 0.04 1.0"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="link1"/><axis xyz="0 1 0"/></joint>
  <joint name="elbow" type="continuous"><parent link="link1"/><child link="link2"/><origin xyz="0 0 -1.0"/><axis xyz="0 1 0"/></joint>
</robot>
