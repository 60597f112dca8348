<?xml version="1.0"?>
<!-- Jet-HR2 as built (paper Table 1): 17 kg, 830 mm tall, 480 mm legs (hip pitch to ankle).
     REP-103: x forward, y left, z up. base_link sits at the waist, centred between the two waist
     fans. Link masses and centres of mass are fitted so that the takeoff postures P1-P3 of
     config/postures.yaml reproduce the paper's Table 3 (CoM and foot-fan position in base_link).
     Every *_fan link has +z along its thrust. Hip/knee: U8-Lite + 50:1 harmonic drive, 30 N m
     effective; ankle: A80-9 (9:1) then a 28:50 belt. -->
<robot name="jethr2">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.1200 0.0000 0.1175"/>
      <mass value="3.4979"/>
      <inertia ixx="0.021570" ixy="0" ixz="0" iyy="0.033696" iyz="0" izz="0.040342"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><box size="0.38 0.22 0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.03"/>
      <geometry><box size="0.38 0.22 0.12"/></geometry>
    </collision>
  </link>
  <link name="imu_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.0500"/>
      <inertia ixx="0.000014" ixy="0" ixz="0" iyy="0.000014" iyz="0" izz="0.000021"/>
    </inertial>
  </link>
  <joint name="imu_joint" type="fixed">
    <parent link="base_link"/>
    <child link="imu_link"/>
    <origin xyz="-0.02 0 0.04"/>
  </joint>
  <!-- TFmini-S rangefinder (5 g) under the pelvis; its x axis is the beam (sensor_msgs/Range),
       pitched +90 deg to point down. -->
  <link name="range_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.0050"/>
      <inertia ixx="0.000001" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000001"/>
    </inertial>
  </link>
  <joint name="range_joint" type="fixed">
    <parent link="base_link"/>
    <child link="range_link"/>
    <origin xyz="0.08 0 -0.035" rpy="0 1.5707963 0"/>
  </joint>
  <link name="waist_front_fan">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.4880"/>
      <inertia ixx="0.000529" ixy="0" ixz="0" iyy="0.000529" iyz="0" izz="0.000659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
    </visual>
  </link>
  <joint name="waist_front_fan_joint" type="fixed">
    <parent link="base_link"/>
    <child link="waist_front_fan"/>
    <origin xyz="0.15 0 0"/>
  </joint>
  <link name="waist_rear_fan">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.4880"/>
      <inertia ixx="0.000529" ixy="0" ixz="0" iyy="0.000529" iyz="0" izz="0.000659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
    </visual>
  </link>
  <joint name="waist_rear_fan_joint" type="fixed">
    <parent link="base_link"/>
    <child link="waist_rear_fan"/>
    <origin xyz="-0.15 0 0"/>
  </joint>
  <link name="left_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.6040"/>
      <inertia ixx="0.000448" ixy="0" ixz="0" iyy="0.000448" iyz="0" izz="0.000644"/>
    </inertial>
  </link>
  <joint name="left_hip_roll" type="revolute">
    <parent link="base_link"/>
    <child link="left_hip_roll_link"/>
    <origin xyz="0.03 0.1 -0.08"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.0000" upper="1.5708" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="left_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.6040"/>
      <inertia ixx="0.000448" ixy="0" ixz="0" iyy="0.000448" iyz="0" izz="0.000644"/>
    </inertial>
  </link>
  <joint name="left_hip_yaw" type="revolute">
    <parent link="left_hip_roll_link"/>
    <child link="left_hip_yaw_link"/>
    <origin xyz="0 0 -0.04"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0000" upper="2.3562" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="left_thigh">
    <inertial>
      <origin xyz="0.0800 0.0000 -0.1481"/>
      <mass value="1.5421"/>
      <inertia ixx="0.008224" ixy="0" ixz="0" iyy="0.008224" iyz="0" izz="0.001645"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.12"/>
      <geometry><box size="0.07 0.06 0.24"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.12"/>
      <geometry><box size="0.07 0.06 0.24"/></geometry>
    </collision>
  </link>
  <joint name="left_hip_pitch" type="revolute">
    <parent link="left_hip_yaw_link"/>
    <child link="left_thigh"/>
    <origin xyz="0 0 -0.02"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="left_shank">
    <inertial>
      <origin xyz="0.0007 0.0000 -0.2000"/>
      <mass value="2.0000"/>
      <inertia ixx="0.010200" ixy="0" ixz="0" iyy="0.010200" iyz="0" izz="0.001200"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.05 0.05 0.22"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.05 0.05 0.22"/></geometry>
    </collision>
  </link>
  <joint name="left_knee" type="revolute">
    <parent link="left_thigh"/>
    <child link="left_shank"/>
    <origin xyz="0 0 -0.24"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9199" upper="1.9199" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="left_foot">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.0354"/>
      <mass value="1.0000"/>
      <inertia ixx="0.001500" ixy="0" ixz="0" iyy="0.004333" iyz="0" izz="0.005233"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.22 0.12 0.02"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.22 0.12 0.02"/></geometry>
    </collision>
  </link>
  <joint name="left_ankle_pitch" type="revolute">
    <parent link="left_shank"/>
    <child link="left_foot"/>
    <origin xyz="0 0 -0.24"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2689" upper="1.0472" effort="32.14" velocity="14.37"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="left_foot_fan">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.4880"/>
      <inertia ixx="0.000529" ixy="0" ixz="0" iyy="0.000529" iyz="0" izz="0.000659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
    </visual>
  </link>
  <joint name="left_foot_fan_joint" type="fixed">
    <parent link="left_foot"/>
    <child link="left_foot_fan"/>
    <origin xyz="0 0 -0.09"/>
  </joint>
  <link name="right_hip_roll_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.6040"/>
      <inertia ixx="0.000448" ixy="0" ixz="0" iyy="0.000448" iyz="0" izz="0.000644"/>
    </inertial>
  </link>
  <joint name="right_hip_roll" type="revolute">
    <parent link="base_link"/>
    <child link="right_hip_roll_link"/>
    <origin xyz="0.03 -0.1 -0.08"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0.0000" upper="1.5708" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="right_hip_yaw_link">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.6040"/>
      <inertia ixx="0.000448" ixy="0" ixz="0" iyy="0.000448" iyz="0" izz="0.000644"/>
    </inertial>
  </link>
  <joint name="right_hip_yaw" type="revolute">
    <parent link="right_hip_roll_link"/>
    <child link="right_hip_yaw_link"/>
    <origin xyz="0 0 -0.04"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0.0000" upper="2.3562" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="right_thigh">
    <inertial>
      <origin xyz="0.0800 0.0000 -0.1481"/>
      <mass value="1.5421"/>
      <inertia ixx="0.008224" ixy="0" ixz="0" iyy="0.008224" iyz="0" izz="0.001645"/>
    </inertial>
    <visual>
      <origin xyz="0.02 0 -0.12"/>
      <geometry><box size="0.07 0.06 0.24"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.02 0 -0.12"/>
      <geometry><box size="0.07 0.06 0.24"/></geometry>
    </collision>
  </link>
  <joint name="right_hip_pitch" type="revolute">
    <parent link="right_hip_yaw_link"/>
    <child link="right_thigh"/>
    <origin xyz="0 0 -0.02"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="1.5708" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="right_shank">
    <inertial>
      <origin xyz="0.0007 0.0000 -0.2000"/>
      <mass value="2.0000"/>
      <inertia ixx="0.010200" ixy="0" ixz="0" iyy="0.010200" iyz="0" izz="0.001200"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.05 0.05 0.22"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.05 0.05 0.22"/></geometry>
    </collision>
  </link>
  <joint name="right_knee" type="revolute">
    <parent link="right_thigh"/>
    <child link="right_shank"/>
    <origin xyz="0 0 -0.24"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.9199" upper="1.9199" effort="30.0" velocity="7.5"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="right_foot">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.0354"/>
      <mass value="1.0000"/>
      <inertia ixx="0.001500" ixy="0" ixz="0" iyy="0.004333" iyz="0" izz="0.005233"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.22 0.12 0.02"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 -0.12"/>
      <geometry><box size="0.22 0.12 0.02"/></geometry>
    </collision>
  </link>
  <joint name="right_ankle_pitch" type="revolute">
    <parent link="right_shank"/>
    <child link="right_foot"/>
    <origin xyz="0 0 -0.24"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2689" upper="1.0472" effort="32.14" velocity="14.37"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>
  <link name="right_foot_fan">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000"/>
      <mass value="0.4880"/>
      <inertia ixx="0.000529" ixy="0" ixz="0" iyy="0.000529" iyz="0" izz="0.000659"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.07"/></geometry>
    </visual>
  </link>
  <joint name="right_foot_fan_joint" type="fixed">
    <parent link="right_foot"/>
    <child link="right_foot_fan"/>
    <origin xyz="0 0 -0.09"/>
  </joint>
</robot>
