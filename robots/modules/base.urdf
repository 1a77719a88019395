<?xml version="1.0"?>
<!-- ftpf module kit: fixed base plate; output connector 'out' at the world origin, x along the chain, z up -->
<robot name="base">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <link name="base">
    <inertial>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.0833333333333333" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.15"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.1"/></geometry>
      <material name="base_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.05" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.1"/></geometry>
    </collision>
  </link>
  <link name="out">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="base_to_out" type="fixed">
    <parent link="base"/>
    <child link="out"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
