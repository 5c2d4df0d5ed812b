<?xml version="1.0"?>
<!--
  Virtual RIKO 106: a 6R articulated arm with a spherical wrist, about 1 m reach.
  The real RIKO 106 geometry is not public; these dimensions are the project's choice
  (a small industrial arm of the ABB IRB 1200 / KUKA KR 6 class). See docs/robot.md.

  Zero configuration: upper arm vertical, forearm horizontal along base +x.
  Axes: J1 base z; J2, J3 horizontal (y, positive leans the arm forward / down);
  J4 along the forearm (x); J5 y; J6 x. J4, J5 and J6 meet at the wrist centre.
  Flange frame: y out of the flange along the J6 axis (the approach axis of the paper's
  tool "TCP 1 = 0 350 0 0 0 0"); at zero configuration x = base +z, y = base +x,
  z = base +y.
  Units: m, kg, kg m^2, rad, rad/s, N m.
  Visual geometry (cylinders, boxes) is for viewers only (the replay page of rrl run, the
  live view of rrl repl, any URDF viewer); the sensor and the paper's deburring tool are
  drawn on link_6.
-->
<robot name="riko106">

  <!-- Colours of the visual geometry (drawing only: no effect on kinematics or dynamics) -->
  <material name="orange"><color rgba="0.93 0.55 0.13 1"/></material>
  <material name="dark"><color rgba="0.25 0.25 0.28 1"/></material>
  <material name="sensor"><color rgba="0.55 0.60 0.68 1"/></material>
  <material name="tool"><color rgba="0.75 0.75 0.78 1"/></material>

  <link name="base_link">
    <!-- visual: base: a cylinder 240 mm across, up to the J1 bearing -->
    <visual>
      <origin xyz="0 0 0.10" rpy="0 0 0"/>
      <geometry><cylinder radius="0.12" length="0.20"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.104" ixy="0" ixz="0" iyy="0.104" iyz="0" izz="0.108"/>
    </inertial>
  </link>

  <!-- J1: base rotation -->
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="2.618" effort="300"/>
  </joint>

  <link name="link_1">
    <!-- visual: the turret over J1 -->
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><cylinder radius="0.10" length="0.16"/></geometry>
      <material name="orange"/>
    </visual>
    <!-- visual: the shoulder housing around the J2 axis -->
    <visual>
      <origin xyz="0.10 0 0.20" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.20"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.05 0 0.10" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.070" ixy="0" ixz="0" iyy="0.070" iyz="0" izz="0.060"/>
    </inertial>
  </link>

  <!-- J2: shoulder, 0.10 m in front of the J1 axis, 0.40 m above the base -->
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.10 0 0.20" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329" upper="2.356194" velocity="2.618" effort="400"/>
  </joint>

  <link name="link_2">
    <!-- visual: the upper arm, J2 to J3 -->
    <visual>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <geometry><box size="0.10 0.12 0.45"/></geometry>
      <material name="orange"/>
    </visual>
    <!-- visual: the elbow housing around the J3 axis -->
    <visual>
      <origin xyz="0 0 0.45" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.18"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.225" rpy="0 0 0"/>
      <mass value="9.0"/>
      <inertia ixx="0.160" ixy="0" ixz="0" iyy="0.160" iyz="0" izz="0.016"/>
    </inertial>
  </link>

  <!-- J3: elbow, upper arm 0.45 m -->
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141593" upper="1.221730" velocity="2.793" effort="200"/>
  </joint>

  <link name="link_3">
    <!-- visual: the elbow block carrying the forearm -->
    <visual>
      <origin xyz="0.04 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.16 0.12 0.12"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.05 0 0.04" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.020" ixy="0" ixz="0" iyy="0.030" iyz="0" izz="0.030"/>
    </inertial>
  </link>

  <!-- J4: forearm roll, axis 0.04 m above the elbow axis -->
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.10 0 0.04" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141593" upper="3.141593" velocity="5.585" effort="50"/>
  </joint>

  <link name="link_4">
    <!-- visual: the forearm along J4 -->
    <visual>
      <origin xyz="0.16 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.32"/></geometry>
      <material name="orange"/>
    </visual>
    <inertial>
      <origin xyz="0.175 0 0" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.0044" ixy="0" ixz="0" iyy="0.038" iyz="0" izz="0.038"/>
    </inertial>
  </link>

  <!-- J5: wrist bend, at the wrist centre 0.45 m along the forearm from the elbow -->
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.181662" upper="2.181662" velocity="5.585" effort="50"/>
  </joint>

  <link name="link_5">
    <!-- visual: the wrist housing around the J5 axis -->
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.10"/></geometry>
      <material name="dark"/>
    </visual>
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.002" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>

  <!-- J6: flange rotation, axis through the wrist centre -->
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-6.108652" upper="6.108652" velocity="7.330" effort="25"/>
  </joint>

  <link name="link_6">
    <!-- visual: the flange, wrist centre to the flange face (J6 axis) -->
    <visual>
      <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.08"/></geometry>
      <material name="dark"/>
    </visual>
    <!-- visual: the force/torque sensor on the flange, 40 mm -->
    <visual>
      <origin xyz="0.10 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
      <material name="sensor"/>
    </visual>
    <!-- visual: the paper's deburring spindle (TCP 1 = 0 350 0 0 0 0: 350 mm along the flange y axis, which is this link's x) -->
    <visual>
      <origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.26"/></geometry>
      <material name="tool"/>
    </visual>
    <!-- visual: the burr: its end face, 10 mm in radius (the default tool face), is the TCP -->
    <visual>
      <origin xyz="0.405 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.010" length="0.05"/></geometry>
      <material name="tool"/>
    </visual>
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00024" ixy="0" ixz="0" iyy="0.00013" iyz="0" izz="0.00013"/>
    </inertial>
  </link>

  <!-- Flange: 0.08 m beyond the wrist centre; y out of the flange along J6 -->
  <joint name="flange_joint" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0.08 0 0" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
  </joint>

  <link name="flange"/>

</robot>
