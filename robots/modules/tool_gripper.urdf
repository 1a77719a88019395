<?xml version="1.0"?>
<!-- ftpf module kit: gripper: 0.3 kg block 0.1 m long along +x, tool frame 'tcp' at its tip -->
<robot name="tool_gripper">
  <material name="tool_red"><color rgba="0.85 0.2 0.15 1"/></material>
  <link name="in">
    <inertial>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00018" ixy="0" ixz="0" iyy="0.00034" iyz="0" izz="0.00034"/>
    </inertial>
    <visual>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.06 0.06"/></geometry>
      <material name="tool_red"/>
    </visual>
    <collision>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.06 0.06"/></geometry>
    </collision>
  </link>
  <link name="tcp">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="in_to_tcp" type="fixed">
    <parent link="in"/>
    <child link="tcp"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
