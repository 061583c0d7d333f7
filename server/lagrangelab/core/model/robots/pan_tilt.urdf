<?xml version="1.0"?>
<!-- A pan-tilt head (our own numbers) with a camera on a fixed mount. -->
<robot name="pan_tilt">
  <link name="base"><visual><geometry><cylinder radius="0.08" length="0.05"/></geometry></visual></link>
  <link name="yaw_link">
    <inertial><origin xyz="0 0 0.05" rpy="0 0 0"/><mass value="1.0"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.02"/></inertial>
    <visual><origin xyz="0 0 0.05"/><geometry><box size="0.1 0.1 0.1"/></geometry></visual>
  </link>
  <link name="pitch_link">
    <inertial><origin xyz="0.2 0 0"/><mass value="0.5"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.004" iyz="0" izz="0.004"/></inertial>
    <visual><origin xyz="0.1 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry></visual>
  </link>
  <link name="camera"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="pan" type="continuous"><parent link="base"/><child link="yaw_link"/><origin xyz="0 0 0.3"/><axis xyz="0 0 1"/></joint>
  <joint name="tilt" type="revolute"><parent link="yaw_link"/><child link="pitch_link"/><origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1.2" upper="1.2" effort="5" velocity="3"/></joint>
  <joint name="camera_mount" type="fixed"><parent link="pitch_link"/><child link="camera"/><origin xyz="0.3 0 0" rpy="0 0 1.5708"/></joint>
</robot>
