<?xml version="1.0"?>
<!-- Fig. 2 (left): two 1 kg point masses on a vertical line; the first slides on the
     ground rail, the second on a rail carried by the first (prismatic joints along z). -->
<robot name="chain">
  <link name="ground"/>
  <link name="mass1">
    <inertial><mass value="1.0"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.05"/></geometry><material name="blue"><color rgba="0.25 0.45 0.8 1"/></material></visual>
  </link>
  <link name="mass2">
    <inertial><mass value="1.0"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><geometry><sphere radius="0.05"/></geometry><material name="orange"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <joint name="slide1" type="prismatic"><parent link="ground"/><child link="mass1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="slide2" type="prismatic"><parent link="mass1"/><child link="mass2"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
</robot>
