<?xml version="1.0"?>
<!-- A branching tree of every joint kind the compiled kernel builds: revolute about z, x, a skew axis, y, -x
     and -z, continuous about y and two skew axes, prismatic along x, a skew axis and z; bodies with offset,
     turned centres of mass and full rotational inertias. Link 1 carries two branches, and the base two
     chains (one of them on a prismatic joint). -->
<robot name="every_joint">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.02 -0.01 0.1" rpy="0.1 0.2 -0.3"/><mass value="2.0"/>
    <inertia ixx="0.02" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0015" izz="0.015"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.15 0.02 -0.03" rpy="-0.2 0 0.4"/><mass value="1.2"/>
    <inertia ixx="0.006" ixy="-0.0005" ixz="0.0008" iyy="0.012" iyz="0" izz="0.01"/></inertial></link>
  <link name="l3"><inertial><origin xyz="0.0 0.12 0.05" rpy="0 0.3 0"/><mass value="0.9"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.003" iyz="-0.0004" izz="0.005"/></inertial></link>
  <link name="l4"><inertial><origin xyz="0.05 0.0 0.08"/><mass value="0.6"/>
    <inertia ixx="0.002" ixy="0" ixz="0.0003" iyy="0.0025" iyz="0" izz="0.0015"/></inertial></link>
  <link name="l5"><inertial><origin xyz="-0.03 0.04 0.02" rpy="0.5 -0.1 0.2"/><mass value="0.4"/>
    <inertia ixx="0.001" ixy="0.0001" ixz="0.0001" iyy="0.0012" iyz="-0.0002" izz="0.0009"/></inertial></link>
  <link name="l6"><inertial><origin xyz="0.1 0.0 0.0"/><mass value="1.5"/>
    <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.01" iyz="0.0005" izz="0.01"/></inertial></link>
  <link name="l7"><inertial><origin xyz="0.0 0.05 -0.02" rpy="0 0 0.7"/><mass value="0.8"/>
    <inertia ixx="0.002" ixy="0.0003" ixz="0" iyy="0.002" iyz="0" izz="0.003"/></inertial></link>
  <link name="l8"><inertial><origin xyz="0.2 0.01 0.0" rpy="0.3 0 0"/><mass value="0.5"/>
    <inertia ixx="0.0005" ixy="0" ixz="0.0001" iyy="0.004" iyz="0" izz="0.004"/></inertial></link>
  <joint name="turn_z" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="50" velocity="2"/></joint>
  <joint name="turn_x" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.05 0.02 0.3" rpy="0.3 -0.2 0.1"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="50" velocity="2"/></joint>
  <joint name="turn_skew" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.3 0 0" rpy="0 0.5 0"/>
    <axis xyz="0.36 0.48 0.8"/><limit lower="-2" upper="2" effort="30" velocity="2"/></joint>
  <joint name="spin_y" type="continuous"><parent link="l3"/><child link="l4"/><origin xyz="0 0.25 0.05" rpy="-0.4 0 0.2"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="spin_skew" type="continuous"><parent link="l4"/><child link="l5"/><origin xyz="0.1 0 0.15"/>
    <axis xyz="0 0.6 0.8"/></joint>
  <joint name="slide_x" type="prismatic"><parent link="l1"/><child link="l6"/><origin xyz="0 -0.1 0.1" rpy="0 0 -0.6"/>
    <axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" effort="100" velocity="1"/></joint>
  <joint name="slide_skew" type="prismatic"><parent link="l6"/><child link="l7"/><origin xyz="0.2 0 0" rpy="0.2 0.1 0"/>
    <axis xyz="0.8 0 0.6"/><limit lower="-0.2" upper="0.2" effort="100" velocity="1"/></joint>
  <joint name="turn_y" type="revolute"><parent link="l7"/><child link="l8"/><origin xyz="0 0.1 0"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <link name="l9"><inertial><origin xyz="0.1 0 0.05"/><mass value="0.3"/>
    <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.001" iyz="0.0001" izz="0.001"/></inertial></link>
  <link name="r1"><inertial><origin xyz="0 0.05 0.1" rpy="0.2 0.1 0"/><mass value="1.1"/>
    <inertia ixx="0.004" ixy="0.0002" ixz="0" iyy="0.005" iyz="0" izz="0.003"/></inertial></link>
  <link name="r2"><inertial><origin xyz="0.08 0 -0.02"/><mass value="0.7"/>
    <inertia ixx="0.002" ixy="0" ixz="-0.0002" iyy="0.0015" iyz="0" izz="0.002"/></inertial></link>
  <link name="r3"><inertial><origin xyz="0 -0.04 0.06" rpy="0 0 0.3"/><mass value="0.4"/>
    <inertia ixx="0.0008" ixy="0.0001" ixz="0" iyy="0.0009" iyz="0" izz="0.0006"/></inertial></link>
  <joint name="turn_minus_x" type="revolute"><parent link="l8"/><child link="l9"/><origin xyz="0.3 0 0" rpy="0 0 0.2"/>
    <axis xyz="-1 0 0"/><limit lower="-1.5" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="lift" type="prismatic"><parent link="base"/><child link="r1"/><origin xyz="-0.3 0.2 0.1" rpy="0.1 0 0"/>
    <axis xyz="0 0 1"/><limit lower="-0.2" upper="0.2" effort="100" velocity="1"/></joint>
  <joint name="spin_skew_low" type="continuous"><parent link="r1"/><child link="r2"/><origin xyz="0 0 0.2"/>
    <axis xyz="0.6 0 0.8"/></joint>
  <joint name="turn_minus_z" type="revolute"><parent link="r2"/><child link="r3"/><origin xyz="0.15 0 0" rpy="0.3 0 0"/>
    <axis xyz="0 0 -1"/><limit lower="-2" upper="2" effort="10" velocity="2"/></joint>
</robot>
