<?xml version="1.0"?>
<robot name="broken">
  <link name="a"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="missing"/><axis xyz="0 0 1"/>
