<?xml version="1.0"?>
<!-- A two-link arm in the style of the ROS "rrbot" demo: a fixed base, a continuous
     shoulder, a limited elbow with damping and friction, and a camera fixed to the
     last link (merged into it when the dynamics are derived). -->
<robot name="rrbot">
  <link name="world"/>
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="upper">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0.3"/>
      <mass value="1.0"/>
      <inertia ixx="0.0135" ixy="0" ixz="0" iyy="0.0133" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="lower">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="0.6"/>
      <inertia ixx="0.0046" ixy="0.0001" ixz="0" iyy="0.0045" iyz="0" izz="0.0003"/>
    </inertial>
  </link>
  <link name="camera">
    <inertial>
      <origin xyz="0.01 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="fixed_base" type="fixed">
    <parent link="world"/>
    <child link="base"/>
  </joint>
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0 0 0.1"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.2" friction="0.05"/>
    <limit effort="40" velocity="5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="lower"/>
    <origin xyz="0 0.05 0.4"/>
    <axis xyz="0 1 0"/>
    <dynamics damping="0.1" friction="0.02"/>
    <limit effort="20" velocity="5" lower="-2.5" upper="2.5"/>
  </joint>
  <joint name="camera_mount" type="fixed">
    <parent link="lower"/>
    <child link="camera"/>
    <origin xyz="0 0 0.3" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
