<?xml version="1.0"?>
<!--
  UR10 (CB3), written from Universal Robots' published kinematics and dynamics
  (UR's published DH parameters): DH d1 0.1273, a2 -0.612, a3 -0.5723, d4 0.163941, d5 0.1157, d6 0.0922 m;
  link masses 7.1, 12.7, 4.27, 2.0, 2.0, 0.365 kg; joint limits +-360 deg; speed limits
  120 deg/s (base, shoulder) and 180 deg/s (others); torque limits 330, 330, 150, 56, 56, 56 N m.

  Frames follow the common ROS layout of the UR arms: the DH offset d4 is split over the
  shoulder (0.220941), elbow (-0.1719) and wrist 1 (0.1149) offsets, which sum to 0.163941, and
  joint angles have the same meaning as on the robot's teach pendant. Each link's frame sits on
  its joint axis; a link's long axis is its z. Collision and visual geometry are primitives
  sized like the real links (housings 0.15 m across at the shoulder and elbow, 0.09 m at the
  wrists; tubes 0.108 m and 0.09 m). tool0 is the tool flange: z out of the flange.
-->
<robot name="ur10">
  <!-- MuJoCo's URDF import options: keep every link as its own body (tool0 must exist for the
       tool to attach to) and keep the visual geometry. -->
  <mujoco>
    <compiler angle="radian" fusestatic="false" discardvisual="false" balanceinertia="true"/>
  </mujoco>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025"/>
      <mass value="4.0"/>
      <inertia ixx="0.0061" ixy="0" ixz="0" iyy="0.0061" iyz="0" izz="0.0113"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.038"/>
      <geometry><cylinder radius="0.095" length="0.076"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.038"/>
      <geometry><cylinder radius="0.095" length="0.076"/></geometry>
    </collision>
  </link>

  <!-- The controller's base frame, in which RTDE reports poses: base_link turned by pi about z,
       as in Universal Robots' own descriptions. -->
  <joint name="base_link-base_fixed_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <link name="base"/>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="330" velocity="2.094395"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="7.1"/>
      <inertia ixx="0.0341" ixy="0" ixz="0" iyy="0.0353" iyz="0" izz="0.0216"/>
    </inertial>
    <visual>
      <origin xyz="0 0.09 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.075" length="0.18"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.09 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.075" length="0.18"/></geometry>
    </collision>
  </link>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0.220941 0" rpy="0 1.570796 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" effort="330" velocity="2.094395"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0 0 0.306"/>
      <mass value="12.7"/>
      <inertia ixx="0.7707" ixy="0" ixz="0" iyy="0.7694" iyz="0" izz="0.0281"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.306"/>
      <geometry><cylinder radius="0.054" length="0.48"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.306"/>
      <geometry><cylinder radius="0.054" length="0.48"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 -0.06 0.612" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.075" length="0.17"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 -0.06 0.612" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.075" length="0.17"/></geometry>
    </collision>
  </link>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="0 -0.1719 0.612" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" effort="150" velocity="3.141593"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="0 0 0.28615"/>
      <mass value="4.27"/>
      <inertia ixx="0.3093" ixy="0" ixz="0" iyy="0.3065" iyz="0" izz="0.0101"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.29"/>
      <geometry><cylinder radius="0.045" length="0.46"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.29"/>
      <geometry><cylinder radius="0.045" length="0.46"/></geometry>
    </collision>
  </link>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="0 0 0.5723" rpy="0 1.570796 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" effort="56" velocity="3.141593"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0030" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0026"/>
    </inertial>
    <visual>
      <origin xyz="0 0.05 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.05 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 0.1149 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="56" velocity="3.141593"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0030" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0026"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.045" length="0.12"/></geometry>
    </collision>
  </link>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0 0.1157" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-6.283185" upper="6.283185" effort="56" velocity="3.141593"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0.0721 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.0004" iyz="0" izz="0.0003"/>
    </inertial>
    <visual>
      <origin xyz="0 0.06 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.045" length="0.064"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.06 0" rpy="1.570796 0 0"/>
      <geometry><cylinder radius="0.045" length="0.064"/></geometry>
    </collision>
  </link>

  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0.0922 0" rpy="-1.570796 0 0"/>
  </joint>

  <!-- The tool flange (ISO 9409-1-50-4-M6): z points out of the flange. Tools attach here. -->
  <link name="tool0">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
</robot>
