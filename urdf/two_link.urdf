<?xml version="1.0"?>
<!--
  two_link: the paper's two-link arm (Hashimoto, Xu, Harashima), moving in a
  VERTICAL plane: the x-z plane of the world, gravity along -z.

  Both joints turn about the same horizontal axis, the world's -y axis (the
  shoulder joint frame is turned by pi about z, so each joint's local axis is
  +y and Pinocchio builds fast RY joints). Seen from a camera on the -y side
  (x to the right, z up), positive angles are counter-clockwise.

  Zero configuration (paper eq. 14, gravity term g sin(theta)): both links
  hang straight down. q_shoulder = +pi/2 points the upper arm along +x.

  The dimensions of the paper's arm are lost; every value below is a plausible
  choice for a 1980s geared DC-servo laboratory arm, documented and derived in
  urdf/README.md. The drives (gear ratio, rotor inertia, viscous friction) are
  in two_link.actuators.toml, read by vss_pin.load_robot.

  Units: SI (m, kg, kg m^2, rad, N m, rad/s).
-->
<robot name="two_link">
  <material name="grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="blue"><color rgba="0.2 0.45 0.85 1"/></material>
  <material name="red"><color rgba="0.85 0.15 0.15 1"/></material>

  <!-- Base: floor plate and a column behind the arm plane (y > 0); the
       shoulder axis is 1.0 m above the floor. Fixed to the world. -->
  <link name="base">
    <visual>
      <origin xyz="0 0.15 0.01" rpy="0 0 0"/>
      <geometry><box size="0.40 0.40 0.02"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.15 0.5" rpy="0 0 0"/>
      <geometry><box size="0.10 0.10 1.00"/></geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <!-- shoulder drive housing, axis along y -->
      <origin xyz="0 0.08 1.0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.16"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0.15 0.01" rpy="0 0 0"/>
      <geometry><box size="0.40 0.40 0.02"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0.15 0.5" rpy="0 0 0"/>
      <geometry><box size="0.10 0.10 1.00"/></geometry>
    </collision>
  </link>

  <!-- Shoulder: joint frame turned by pi about z, so local +y = world -y. -->
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 1.0" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="150.0" velocity="2.6"/>
  </joint>

  <!-- Upper arm, L1 = 0.40 m, hanging along its local -z at q = 0.
       3.0 kg = 1.0 kg aluminium tube (60 x 40 mm) + 2.0 kg elbow drive
       (motor, gearhead, encoder, tachometer) at the elbow.
       Inertia about the CoM from the composite (urdf/README.md). -->
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 -0.3333" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.04333" iyy="0.04190" izz="0.003633" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.06 0.04 0.40"/></geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <!-- elbow drive housing, axis along the joint axis -->
      <origin xyz="0 0 -0.4" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.12"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.2" rpy="0 0 0"/>
      <geometry><box size="0.06 0.04 0.40"/></geometry>
    </collision>
  </link>

  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 -0.40" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.6179938779914944" upper="2.6179938779914944" effort="50.0" velocity="3.1"/>
  </joint>

  <!-- Forearm, L2 = 0.35 m (elbow axis to tool point).
       1.2 kg = 0.9 kg aluminium tube (40 x 30 mm) + 0.3 kg wrist flange at the tip. -->
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.21875" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.01628" iyy="0.01633" izz="0.0003175" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.35"/></geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.35" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.03" length="0.05"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.03 0.35"/></geometry>
    </collision>
  </link>

  <!-- Tool point at the forearm tip: the end-effector frame and the payload
       frame (payload 0-3 kg, nominal 1.5 kg, added by vss_pin.Uncertainty). -->
  <joint name="tool_joint" type="fixed">
    <parent link="forearm"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.025"/></geometry>
    </collision>
  </link>
</robot>
