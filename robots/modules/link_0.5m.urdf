<?xml version="1.0"?>
<!-- ftpf module kit: uniform rod, length 0.5 m, mass 0.5 kg along +x; thin-rod inertia I_yy = I_zz = m l^2/12, I_xx = m r^2/2 (r = 0.025 m) -->
<robot name="link_0.5m">
  <material name="link_grey"><color rgba="0.8 0.8 0.82 1"/></material>
  <link name="in">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.00015625" ixy="0" ixz="0" iyy="0.0104166666666667" iyz="0" izz="0.0104166666666667"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.5"/></geometry>
      <material name="link_grey"/>
    </visual>
    <collision>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.5"/></geometry>
    </collision>
  </link>
  <link name="out">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="in_to_out" type="fixed">
    <parent link="in"/>
    <child link="out"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
</robot>
