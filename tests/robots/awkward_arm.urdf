<?xml version="1.0"?>
<!-- A small arm made for the tests of URDF import: a base with a fixed pedestal, negative and
     oblique (non-unit) joint axes, a continuous joint, links welded by fixed joints with rotated
     inertial frames, a locked side branch (revolute, then a mimic joint) and two prismatic
     fingers at the tip (the second a mimic of the first). -->
<robot name="awkward_arm">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <link name="pedestal">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="pedestal_weld" type="fixed">
    <parent link="base"/>
    <child link="pedestal"/>
    <origin xyz="0.01 -0.02 0.2" rpy="0 0 0.3"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.02 0.01 -0.05" rpy="0.1 -0.2 0.3"/>
      <mass value="3.5"/>
      <inertia ixx="0.030" ixy="0.001" ixz="-0.002" iyy="0.025" iyz="0.0005" izz="0.020"/>
    </inertial>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="pedestal"/>
    <child link="link1"/>
    <origin xyz="0 0 0.15" rpy="0.05 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.5" upper="2.0" effort="80" velocity="2.5"/>
    <dynamics damping="0.8" friction="1.2"/>
  </joint>

  <link name="link1_cover">
    <inertial>
      <origin xyz="0.05 0 0.02" rpy="0.4 0.2 -0.1"/>
      <mass value="0.4"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.004"/>
    </inertial>
  </link>
  <joint name="cover_weld" type="fixed">
    <parent link="link1"/>
    <child link="link1_cover"/>
    <origin xyz="0.03 0.02 0.01" rpy="0.3 -0.4 0.5"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.15 0.01 0.02" rpy="0 0.3 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.010" ixy="-0.001" ixz="0.001" iyy="0.060" iyz="0" izz="0.058"/>
    </inertial>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.05 0.0 0.08" rpy="-1.2 0.3 0.7"/>
    <axis xyz="1 1 0.5"/>
    <limit lower="-1.8" upper="1.9" effort="60" velocity="2.0"/>
    <dynamics damping="0.5"/>
  </joint>

  <link name="aux_link">
    <inertial>
      <origin xyz="0.0 0.03 0.0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0012" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="aux_joint" type="revolute">
    <parent link="link2"/>
    <child link="aux_link"/>
    <origin xyz="0.1 -0.05 0.0" rpy="0 1.0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
  </joint>
  <link name="aux_tip">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="aux_mimic" type="revolute">
    <parent link="aux_link"/>
    <child link="aux_tip"/>
    <origin xyz="0.04 0 0" rpy="0 0 0.5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="5" velocity="1"/>
    <mimic joint="aux_joint" multiplier="-1" offset="0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0.12 0 0.01" rpy="0 0 0"/>
      <mass value="1.9"/>
      <inertia ixx="0.004" ixy="0" ixz="0.0005" iyy="0.030" iyz="0" izz="0.029"/>
    </inertial>
  </link>
  <joint name="elbow" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.30 0.02 -0.01" rpy="0 0 0.2"/>
    <axis xyz="0 -1 0"/>
    <limit effort="40" velocity="3.0"/>
    <dynamics damping="0.3" friction="0.7"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0.03 -0.01 0.0" rpy="0.7 0 -0.3"/>
      <mass value="0.9"/>
      <inertia ixx="0.0015" ixy="0" ixz="0" iyy="0.0020" iyz="0" izz="0.0022"/>
    </inertial>
  </link>
  <joint name="wrist" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.25 0 0" rpy="0 0.5 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3" upper="3" effort="10" velocity="4.0"/>
  </joint>

  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="tool_weld" type="fixed">
    <parent link="link4"/>
    <child link="tool"/>
    <origin xyz="0.06 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>

  <link name="finger_a">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="finger_a_slide" type="prismatic">
    <parent link="tool"/>
    <child link="finger_a"/>
    <origin xyz="0 0.02 0.08" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="finger_b">
    <inertial>
      <origin xyz="0 -0.01 0.02" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <joint name="finger_b_slide" type="prismatic">
    <parent link="tool"/>
    <child link="finger_b"/>
    <origin xyz="0 -0.02 0.08" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
    <mimic joint="finger_a_slide"/>
  </joint>
</robot>
