<?xml version="1.0"?>
<!-- A 3-DOF elbow arm (our own numbers): a base yaw joint, then shoulder and elbow pitch joints. -->
<robot name="elbow_arm">
  <link name="base"><visual><geometry><cylinder radius="0.1" length="0.1"/></geometry></visual></link>
  <link name="turret">
    <inertial><origin xyz="0 0 0.1"/><mass value="2.0"/><inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial>
    <visual><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.07" length="0.2"/></geometry></visual>
  </link>
  <link name="upper_arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="1.5"/><inertia ixx="0.002" ixy="0" ixz="0" iyy="0.021" iyz="0" izz="0.021"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.04" length="0.4"/></geometry></visual>
  </link>
  <link name="forearm">
    <inertial><origin xyz="0.15 0 0"/><mass value="1.0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.008" iyz="0" izz="0.008"/></inertial>
    <visual><origin xyz="0.15 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.03" length="0.3"/></geometry></visual>
  </link>
  <joint name="yaw" type="continuous"><parent link="base"/><child link="turret"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="turret"/><child link="upper_arm"/><origin xyz="0 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="40" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3"/></joint>
</robot>
