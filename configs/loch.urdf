<?xml version="1.0"?>
<!-- LOCH adult-size biped humanoid: 1.8 m standing, 80 kg, 14 walking joints.
     Root link: pelvis, its frame is {PV} (x forward, y left, z up).
     {LF} / {RF}: frames of l_foot / r_foot, carried by the ankle roll joints; origin at the
     ankle, axes as {PV} when every joint is zero. l_sole / r_sole: the sole plane, 0.10 m
     under the ankle. l_fsr_* / r_fsr_*: the four sole pressure sensors at the sole corners
     (fl = front left, fr = front right, rl = rear left, rr = rear right).
     Units: metres, radians, kilograms, N m, rad/s. -->
<robot name="loch">
  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
  <material name="blue"><color rgba="0.2 0.3 0.8 1"/></material>
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.09375" ixy="0" ixz="0" iyy="0.052083333" iyz="0" izz="0.108333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.2 0.3 0.15"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.2 0.3 0.15"/></geometry>
    </collision>
  </link>
  <link name="l_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001066667" ixy="0" ixz="0" iyy="0.001066667" iyz="0" izz="0.001066667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
    </collision>
  </link>
  <link name="l_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision>
  </link>
  <link name="l_thigh">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0776" ixy="0" ixz="0" iyy="0.0776" iyz="0" izz="0.0108"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.38"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.38"/></geometry>
    </collision>
  </link>
  <link name="l_shank">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.044304167" ixy="0" ixz="0" iyy="0.044304167" iyz="0" izz="0.004375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.38"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.38"/></geometry>
    </collision>
  </link>
  <link name="l_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
    </collision>
  </link>
  <link name="l_foot">
    <inertial>
      <origin xyz="0.02 0 -0.07" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0029" ixy="0" ixz="0" iyy="0.00765" iyz="0" izz="0.00965"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.24 0.14 0.06"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.24 0.14 0.06"/></geometry>
    </collision>
  </link>
  <link name="l_sole"/>
  <link name="l_fsr_fl"/>
  <link name="l_fsr_fr"/>
  <link name="l_fsr_rl"/>
  <link name="l_fsr_rr"/>
  <joint name="l_hip_yaw" type="revolute">
    <origin xyz="0 0.09 -0.08" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="l_hip_yaw_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.8" effort="150" velocity="6.0"/>
  </joint>
  <joint name="l_hip_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_hip_yaw_link"/>
    <child link="l_hip_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.4" upper="0.6" effort="200" velocity="6.0"/>
  </joint>
  <joint name="l_hip_pitch" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_hip_roll_link"/>
    <child link="l_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.6" effort="250" velocity="7.0"/>
  </joint>
  <joint name="l_knee" type="revolute">
    <origin xyz="0 0 -0.38" rpy="0 0 0"/>
    <parent link="l_thigh"/>
    <child link="l_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="250" velocity="8.0"/>
  </joint>
  <joint name="l_ankle_pitch" type="revolute">
    <origin xyz="0 0 -0.38" rpy="0 0 0"/>
    <parent link="l_shank"/>
    <child link="l_ankle_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="0.8" effort="200" velocity="7.0"/>
  </joint>
  <joint name="l_ankle_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="l_ankle_link"/>
    <child link="l_foot"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="150" velocity="6.0"/>
  </joint>
  <joint name="l_sole_joint" type="fixed">
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <parent link="l_foot"/>
    <child link="l_sole"/>
  </joint>
  <joint name="l_fsr_fl_joint" type="fixed">
    <origin xyz="0.12 0.07 0" rpy="0 0 0"/>
    <parent link="l_sole"/>
    <child link="l_fsr_fl"/>
  </joint>
  <joint name="l_fsr_fr_joint" type="fixed">
    <origin xyz="0.12 -0.07 0" rpy="0 0 0"/>
    <parent link="l_sole"/>
    <child link="l_fsr_fr"/>
  </joint>
  <joint name="l_fsr_rl_joint" type="fixed">
    <origin xyz="-0.12 0.07 0" rpy="0 0 0"/>
    <parent link="l_sole"/>
    <child link="l_fsr_rl"/>
  </joint>
  <joint name="l_fsr_rr_joint" type="fixed">
    <origin xyz="-0.12 -0.07 0" rpy="0 0 0"/>
    <parent link="l_sole"/>
    <child link="l_fsr_rr"/>
  </joint>
  <link name="r_hip_yaw_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001066667" ixy="0" ixz="0" iyy="0.001066667" iyz="0" izz="0.001066667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
    </collision>
  </link>
  <link name="r_hip_roll_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.0025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.1 0.1"/></geometry>
    </collision>
  </link>
  <link name="r_thigh">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.0776" ixy="0" ixz="0" iyy="0.0776" iyz="0" izz="0.0108"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.38"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.38"/></geometry>
    </collision>
  </link>
  <link name="r_shank">
    <inertial>
      <origin xyz="0 0 -0.17" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.044304167" ixy="0" ixz="0" iyy="0.044304167" iyz="0" izz="0.004375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.38"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.19" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.38"/></geometry>
    </collision>
  </link>
  <link name="r_ankle_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0003"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
    </collision>
  </link>
  <link name="r_foot">
    <inertial>
      <origin xyz="0.02 0 -0.07" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0029" ixy="0" ixz="0" iyy="0.00765" iyz="0" izz="0.00965"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.24 0.14 0.06"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.24 0.14 0.06"/></geometry>
    </collision>
  </link>
  <link name="r_sole"/>
  <link name="r_fsr_fl"/>
  <link name="r_fsr_fr"/>
  <link name="r_fsr_rl"/>
  <link name="r_fsr_rr"/>
  <joint name="r_hip_yaw" type="revolute">
    <origin xyz="0 -0.09 -0.08" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="r_hip_yaw_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.5" effort="150" velocity="6.0"/>
  </joint>
  <joint name="r_hip_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_hip_yaw_link"/>
    <child link="r_hip_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.4" effort="200" velocity="6.0"/>
  </joint>
  <joint name="r_hip_pitch" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_hip_roll_link"/>
    <child link="r_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="0.6" effort="250" velocity="7.0"/>
  </joint>
  <joint name="r_knee" type="revolute">
    <origin xyz="0 0 -0.38" rpy="0 0 0"/>
    <parent link="r_thigh"/>
    <child link="r_shank"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="2.3" effort="250" velocity="8.0"/>
  </joint>
  <joint name="r_ankle_pitch" type="revolute">
    <origin xyz="0 0 -0.38" rpy="0 0 0"/>
    <parent link="r_shank"/>
    <child link="r_ankle_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="0.8" effort="200" velocity="7.0"/>
  </joint>
  <joint name="r_ankle_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="r_ankle_link"/>
    <child link="r_foot"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.5" effort="150" velocity="6.0"/>
  </joint>
  <joint name="r_sole_joint" type="fixed">
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <parent link="r_foot"/>
    <child link="r_sole"/>
  </joint>
  <joint name="r_fsr_fl_joint" type="fixed">
    <origin xyz="0.12 0.07 0" rpy="0 0 0"/>
    <parent link="r_sole"/>
    <child link="r_fsr_fl"/>
  </joint>
  <joint name="r_fsr_fr_joint" type="fixed">
    <origin xyz="0.12 -0.07 0" rpy="0 0 0"/>
    <parent link="r_sole"/>
    <child link="r_fsr_fr"/>
  </joint>
  <joint name="r_fsr_rl_joint" type="fixed">
    <origin xyz="-0.12 0.07 0" rpy="0 0 0"/>
    <parent link="r_sole"/>
    <child link="r_fsr_rl"/>
  </joint>
  <joint name="r_fsr_rr_joint" type="fixed">
    <origin xyz="-0.12 -0.07 0" rpy="0 0 0"/>
    <parent link="r_sole"/>
    <child link="r_fsr_rr"/>
  </joint>
  <link name="waist_yaw_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003466667" ixy="0" ixz="0" iyy="0.003466667" iyz="0" izz="0.0048"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.08"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 0.08"/></geometry>
    </collision>
  </link>
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="1.733333333" ixy="0" ixz="0" iyy="1.408333333" iyz="0" izz="0.741666667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><box size="0.25 0.4 0.56"/></geometry>
      <material name="blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.28" rpy="0 0 0"/>
      <geometry><box size="0.25 0.4 0.56"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.66" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.66" rpy="0 0 0"/>
      <geometry><sphere radius="0.1"/></geometry>
    </collision>
  </link>
  <joint name="waist_yaw" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="waist_yaw_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" effort="150" velocity="4.0"/>
  </joint>
  <joint name="waist_pitch" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="waist_yaw_link"/>
    <child link="trunk"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.6" effort="250" velocity="4.0"/>
  </joint>
</robot>
