<?xml version="1.0"?>
<!-- A 6-DOF industrial-style arm (our own numbers, in the spirit of a UR or PUMA layout): a base
     yaw joint, shoulder and elbow pitch joints with the sideways offsets of a UR arm, then a
     wrist of three joints (pitch, yaw, tool roll) and a massless tool frame on a fixed joint.
     Reach about 1 m, 18 kg in all; each link's inertia is that of a solid cylinder of its size
     (m r²/2 about its axis, m (3 r² + L²)/12 across it). At zero the arm stretches out along +x. -->
<robot name="six_axis_arm">
  <link name="base">
    <visual><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.09" length="0.1"/></geometry></visual>
  </link>
  <link name="turret">
    <inertial><origin xyz="0 0 0.08"/><mass value="4.0"/>
      <inertia ixx="0.014158" ixy="0" ixz="0" iyy="0.014158" iyz="0" izz="0.01125"/></inertial>
    <visual><origin xyz="0 0 0.08"/><geometry><cylinder radius="0.075" length="0.16"/></geometry></visual>
    <visual><origin xyz="0 0.06 0.16" rpy="1.5708 0 0"/><geometry><cylinder radius="0.075" length="0.12"/></geometry></visual>
  </link>
  <link name="upper_arm">
    <inertial><origin xyz="0.225 0 0"/><mass value="8.0"/>
      <inertia ixx="0.0144" ixy="0" ixz="0" iyy="0.1422" iyz="0" izz="0.1422"/></inertial>
    <visual><origin xyz="0.225 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.06" length="0.45"/></geometry></visual>
    <visual><origin xyz="0.45 -0.05 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.065" length="0.1"/></geometry></visual>
  </link>
  <link name="forearm">
    <inertial><origin xyz="0.2 0 0"/><mass value="3.2"/>
      <inertia ixx="0.00324" ixy="0" ixz="0" iyy="0.044287" iyz="0" izz="0.044287"/></inertial>
    <visual><origin xyz="0.2 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.045" length="0.4"/></geometry></visual>
  </link>
  <link name="wrist1">
    <inertial><origin xyz="0 0.06 0"/><mass value="1.3"/>
      <inertia ixx="0.00208" ixy="0" ixz="0" iyy="0.00104" iyz="0" izz="0.00208"/></inertial>
    <visual><origin xyz="0 0.06 0" rpy="1.5708 0 0"/><geometry><cylinder radius="0.04" length="0.12"/></geometry></visual>
  </link>
  <link name="wrist2">
    <inertial><origin xyz="0.05 0 0"/><mass value="1.1"/>
      <inertia ixx="0.00088" ixy="0" ixz="0" iyy="0.0013567" iyz="0" izz="0.0013567"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.04" length="0.09"/></geometry></visual>
    <visual><origin xyz="0.05 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.035" length="0.1"/></geometry></visual>
  </link>
  <link name="flange">
    <inertial><origin xyz="0.03 0 0"/><mass value="0.35"/>
      <inertia ixx="0.00021438" ixy="0" ixz="0" iyy="0.00021219" iyz="0" izz="0.00021219"/></inertial>
    <visual><origin xyz="0.03 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.035" length="0.06"/></geometry></visual>
    <visual><origin xyz="0.065 0 0"/><geometry><box size="0.01 0.05 0.05"/></geometry></visual>
  </link>
  <link name="tool0"/>
  <joint name="base_yaw" type="revolute"><parent link="base"/><child link="turret"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="150" velocity="2.1"/></joint>
  <joint name="shoulder" type="revolute"><parent link="turret"/><child link="upper_arm"/>
    <origin xyz="0 0.12 0.16"/><axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" effort="150" velocity="2.1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.45 -0.1 0"/><axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="80" velocity="3.1"/></joint>
  <joint name="wrist_1" type="revolute"><parent link="forearm"/><child link="wrist1"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 1 0"/><limit lower="-3.1416" upper="3.1416" effort="28" velocity="3.1"/></joint>
  <joint name="wrist_2" type="revolute"><parent link="wrist1"/><child link="wrist2"/>
    <origin xyz="0 0.11 0"/><axis xyz="0 0 1"/><limit lower="-3.1416" upper="3.1416" effort="28" velocity="3.1"/></joint>
  <joint name="wrist_3" type="revolute"><parent link="wrist2"/><child link="flange"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 0 0"/><limit lower="-6.2832" upper="6.2832" effort="12" velocity="3.1"/></joint>
  <joint name="tool_mount" type="fixed"><parent link="flange"/><child link="tool0"/><origin xyz="0.07 0 0"/></joint>
</robot>
