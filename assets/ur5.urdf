<?xml version="1.0"?>
<!-- UR5 for celltwin, written from public UR5 facts (seed 001 Table 1; the classic DH set):
     d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915, d5 = 0.09465, d6 = 0.0823 m,
     alpha = (pi/2, 0, 0, pi/2, -pi/2, 0); link masses 3.7, 8.393, 2.275, 1.219, 1.219, 0.1879 kg.
     Frames: `base` is the DH base frame (z up, no pi turn as in ROS ur_description's base_link).
     Link i's frame is DH frame i-1 turned by joint angle q_i about its z axis, so joint i+1's
     origin is DH row i's fixed part Tz(d_i) Tx(a_i) Rx(alpha_i), and q = 0 is the DH zero.
     `tool0` equals DH frame 6. Centres of mass and inertias are estimates from the link shapes.
     No collision geometry: the arm moves in free space above the conveyor. -->
<robot name="ur5">
  <link name="base">
    <inertial><origin xyz="0 0 0.03"/><mass value="4.0"/><inertia ixx="0.0061" ixy="0" ixz="0" iyy="0.0061" iyz="0" izz="0.0056"/></inertial>
  </link>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0.07"/><mass value="3.7"/><inertia ixx="0.0103" ixy="0" ixz="0" iyy="0.0103" iyz="0" izz="0.0067"/></inertial>
  </link>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0 0.12"/><mass value="8.393"/><inertia ixx="0.0151" ixy="0" ixz="0" iyy="0.1339" iyz="0" izz="0.1339"/></inertial>
  </link>
  <link name="forearm_link">
    <inertial><origin xyz="-0.196125 0 0.02"/><mass value="2.275"/><inertia ixx="0.0041" ixy="0" ixz="0" iyy="0.0312" iyz="0" izz="0.0312"/></inertial>
  </link>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0.09"/><mass value="1.219"/><inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0022"/></inertial>
  </link>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0.085"/><mass value="1.219"/><inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.0022"/></inertial>
  </link>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 0.06"/><mass value="0.1879"/><inertia ixx="0.00013" ixy="0" ixz="0" iyy="0.00013" iyz="0" izz="0.00018"/></inertial>
  </link>
  <!-- A token inertial keeps the loader from squeezing the frame-only tool flange out. -->
  <link name="tool0">
    <inertial><origin xyz="0 0 0"/><mass value="0.001"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
  </link>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base"/><child link="shoulder_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="150" velocity="3.15"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/><child link="upper_arm_link"/>
    <origin xyz="0 0 0.089159" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="150" velocity="3.15"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.141593" upper="3.141593" effort="150" velocity="3.15"/>
  </joint>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/><child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="28" velocity="3.2"/>
  </joint>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/><child link="wrist_2_link"/>
    <origin xyz="0 0 0.10915" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="28" velocity="3.2"/>
  </joint>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/><child link="wrist_3_link"/>
    <origin xyz="0 0 0.09465" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-6.283185" upper="6.283185" effort="28" velocity="3.2"/>
  </joint>
  <joint name="tool0_joint" type="fixed">
    <parent link="wrist_3_link"/><child link="tool0"/>
    <origin xyz="0 0 0.0823" rpy="0 0 0"/>
  </joint>
</robot>
