<?xml version="1.0"?>
<!-- A differential-drive robot on flat ground (Lagrange Lab's own file).
     odom is the ground; base_link moves on the planar joint base_joint (axis 0 0 1). The base
     frame's origin B is the middle of the wheel axle, x forward, y to the left, z up (REP 103).
     A 6 kg payload sits off-centre (forward and to the left; its inertia's axes rolled by 0.3 rad), so the centre of mass C of the whole
     robot is off B. Two driven wheels (radius 0.05 m, track 0.40 m) turn on continuous joints
     about +y; a caster at the back swivels about the vertical and carries a small wheel. -->
<robot name="diff_drive">
  <link name="odom"/>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.56 0.34 0.12"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0.02 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05417" ixy="0" ixz="0" iyy="0.13667" iyz="0" izz="0.17883"/>
    </inertial>
  </link>
  <joint name="base_joint" type="planar">
    <parent link="odom"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="payload">
    <visual>
      <geometry><box size="0.12 0.12 0.1"/></geometry>
    </visual>
    <inertial>
      <origin xyz="0 0 0" rpy="0.3 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0122" ixy="0" ixz="0" iyy="0.0122" iyz="0" izz="0.0144"/>
    </inertial>
  </link>
  <joint name="payload_mount" type="fixed">
    <parent link="base_link"/>
    <child link="payload"/>
    <origin xyz="0.2 0.1 0.16" rpy="0 0 0"/>
  </joint>

  <link name="wheel_left">
    <visual>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </visual>
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.00035" ixy="0" ixz="0" iyy="0.00035" iyz="0" izz="0.000625"/>
    </inertial>
  </link>
  <joint name="wheel_left_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_left"/>
    <origin xyz="0 0.2 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="wheel_right">
    <visual>
      <geometry><cylinder radius="0.05" length="0.03"/></geometry>
    </visual>
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.00035" ixy="0" ixz="0" iyy="0.00035" iyz="0" izz="0.000625"/>
    </inertial>
  </link>
  <joint name="wheel_right_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel_right"/>
    <origin xyz="0 -0.2 0" rpy="-1.5708 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="caster_swivel">
    <inertial>
      <origin xyz="-0.015 0 -0.01" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00002"/>
    </inertial>
  </link>
  <joint name="caster_swivel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="caster_swivel"/>
    <origin xyz="-0.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <link name="caster_wheel">
    <visual>
      <geometry><sphere radius="0.03"/></geometry>
    </visual>
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.000036" ixy="0" ixz="0" iyy="0.000036" iyz="0" izz="0.000036"/>
    </inertial>
  </link>
  <joint name="caster_wheel_joint" type="continuous">
    <parent link="caster_swivel"/>
    <child link="caster_wheel"/>
    <origin xyz="-0.03 0 -0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
