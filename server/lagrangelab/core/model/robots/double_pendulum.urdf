<?xml version="1.0"?>
<!-- A double pendulum: two links hanging from the same horizontal axis (y), each with its mass
     at its end and a small inertia (a 3 cm ball's). Written for Lagrange Lab with our own numbers
     in the spirit of the BSD-licensed double_pendulum of example-robot-data (Gepetto), which we
     do not vendor. At zero both links hang straight down (gravity along -z). -->
<robot name="double_pendulum">
  <link name="base">
    <visual><origin xyz="0 0 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.02" length="0.1"/></geometry></visual>
  </link>
  <link name="link1">
    <inertial><origin xyz="0 0 -0.4"/><mass value="1.2"/>
      <inertia ixx="0.000432" ixy="0" ixz="0" iyy="0.000432" iyz="0" izz="0.000432"/></inertial>
    <visual><origin xyz="0 0 -0.2"/><geometry><cylinder radius="0.008" length="0.4"/></geometry></visual>
    <visual><origin xyz="0 0 -0.4"/><geometry><sphere radius="0.03"/></geometry></visual>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 0 -0.3"/><mass value="0.6"/>
      <inertia ixx="0.000216" ixy="0" ixz="0" iyy="0.000216" iyz="0" izz="0.000216"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.008" length="0.3"/></geometry></visual>
    <visual><origin xyz="0 0 -0.3"/><geometry><sphere radius="0.03"/></geometry></visual>
  </link>
  <joint name="q1" type="continuous"><parent link="base"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/></joint>
  <joint name="q2" type="continuous"><parent link="link1"/><child link="link2"/><origin xyz="0 0 -0.4"/><axis xyz="0 1 0"/></joint>
</robot>
