<?xml version="1.0"?>
<!-- Fig. 1 of the paper: a pendulum held by a torsional spring. A 1 kg point-like bob on a
     massless 0.5 m rod, q = 0 hanging down, so g(q) = m g l sin q with m g l = 4.905 N m
     (at g = 9.81 m/s^2). The joint is continuous: the bob can go all the way round. -->
<robot name="pendulum">
  <link name="base">
    <visual>
      <geometry><cylinder radius="0.03" length="0.08"/></geometry>
      <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
    </visual>
  </link>
  <link name="rod">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.01" length="0.5"/></geometry>
      <material name="steel"><color rgba="0.7 0.7 0.75 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
    </visual>
    <collision>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><sphere radius="0.05"/></geometry>
    </collision>
  </link>
  <joint name="hinge" type="continuous">
    <parent link="base"/>
    <child link="rod"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
