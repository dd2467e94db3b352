<?xml version="1.0"?>
<!--
  HRP-2-like humanoid model, authored by hand for revctl.

  This is NOT the manufacturer's (Kawada Industries / AIST) HRP-2 model and
  contains no data from it. It is an approximation built from published
  figures: height about 1.54 m, mass about 58 kg, 30 revolute joints with
  HRP-2's joint names and axes, hip width 2 x 0.06 m, thigh 0.30 m,
  shank 0.30 m, ankle to sole 0.105 m, chest joint at (0.032, 0, 0.35) above
  the waist, shoulders at (0.008, +/-0.25, 0.18) from the chest pitch joint,
  upper arm and forearm 0.25 m, joint limits close to the published ranges.
  Masses, centres of mass and inertias are plausible estimates (boxes and
  cylinders), not measured values.

  Conventions: x forward, y left, z up. Root link BODY (the waist); the
  free-flyer root joint is added by software, so there is no world link.
  Extra frames (massless links on fixed joints): right_sole, left_sole,
  right_hand, left_hand, chest, head, head_camera (optical convention:
  z forward, x right, y down).
  Standard half-sitting posture and root placement: hrp2.toml.
-->
<robot name="hrp2">

  <!-- ================= waist ================= -->
  <link name="BODY">
    <inertial>
      <origin xyz="-0.03 0 0.09" rpy="0 0 0"/>
      <mass value="9"/>
      <inertia ixx="0.087" ixy="0" ixz="0" iyy="0.0663" iyz="0" izz="0.0807"/>
    </inertial>
    <visual>
      <origin xyz="-0.02 0 0.09" rpy="0 0 0"/>
      <geometry><box size="0.2 0.26 0.22"/></geometry>
    </visual>
  </link>

  <!-- ================= right leg ================= -->
  <joint name="RLEG_JOINT0" type="revolute">
    <parent link="BODY"/>
    <child link="RLEG_LINK0"/>
    <origin xyz="0 -0.06 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785398" upper="0.523599" effort="150" velocity="4"/>
  </joint>
  <joint name="RLEG_JOINT1" type="revolute">
    <parent link="RLEG_LINK0"/>
    <child link="RLEG_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.610865" upper="0.349066" effort="250" velocity="4"/>
  </joint>
  <joint name="RLEG_JOINT2" type="revolute">
    <parent link="RLEG_LINK1"/>
    <child link="RLEG_LINK2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.181662" upper="0.733038" effort="300" velocity="5"/>
  </joint>
  <joint name="RLEG_JOINT3" type="revolute">
    <parent link="RLEG_LINK2"/>
    <child link="RLEG_LINK3"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.034907" upper="2.617994" effort="300" velocity="5"/>
  </joint>
  <joint name="RLEG_JOINT4" type="revolute">
    <parent link="RLEG_LINK3"/>
    <child link="RLEG_LINK4"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.308997" upper="0.733038" effort="250" velocity="5"/>
  </joint>
  <joint name="RLEG_JOINT5" type="revolute">
    <parent link="RLEG_LINK4"/>
    <child link="RLEG_LINK5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.349066" upper="0.610865" effort="150" velocity="4"/>
  </joint>
  <link name="RLEG_LINK0">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.00125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
    </visual>
  </link>
  <link name="RLEG_LINK1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00181" ixy="0" ixz="0" iyy="0.00221" iyz="0" izz="0.00202"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.11 0.09 0.1"/></geometry>
    </visual>
  </link>
  <link name="RLEG_LINK2">
    <inertial>
      <origin xyz="0 -0.005 -0.13" rpy="0 0 0"/>
      <mass value="4.2"/>
      <inertia ixx="0.035735" ixy="0" ixz="0" iyy="0.03654" iyz="0" izz="0.009275"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.11 0.3"/></geometry>
    </visual>
  </link>
  <link name="RLEG_LINK3">
    <inertial>
      <origin xyz="0.005 0 -0.12" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.021255" ixy="0" ixz="0" iyy="0.0216667" iyz="0" izz="0.00392167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.1 0.09 0.3"/></geometry>
    </visual>
  </link>
  <link name="RLEG_LINK4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00049" ixy="0" ixz="0" iyy="0.00049" iyz="0" izz="0.00049"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.07 0.07"/></geometry>
    </visual>
  </link>
  <link name="RLEG_LINK5">
    <inertial>
      <origin xyz="0.012 -0.002 -0.075" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00309333" ixy="0" ixz="0" iyy="0.00753333" iyz="0" izz="0.00966667"/>
    </inertial>
    <visual>
      <origin xyz="0.015 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.23 0.14 0.03"/></geometry>
    </visual>
  </link>
  <!-- right sole centre, on the ground at half-sitting; z up, x forward -->
  <link name="right_sole"/>
  <joint name="R_FOOT_FIXED" type="fixed">
    <parent link="RLEG_LINK5"/>
    <child link="right_sole"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
  </joint>

  <!-- ================= left leg ================= -->
  <joint name="LLEG_JOINT0" type="revolute">
    <parent link="BODY"/>
    <child link="LLEG_LINK0"/>
    <origin xyz="0 0.06 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.523599" upper="0.785398" effort="150" velocity="4"/>
  </joint>
  <joint name="LLEG_JOINT1" type="revolute">
    <parent link="LLEG_LINK0"/>
    <child link="LLEG_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.349066" upper="0.610865" effort="250" velocity="4"/>
  </joint>
  <joint name="LLEG_JOINT2" type="revolute">
    <parent link="LLEG_LINK1"/>
    <child link="LLEG_LINK2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.181662" upper="0.733038" effort="300" velocity="5"/>
  </joint>
  <joint name="LLEG_JOINT3" type="revolute">
    <parent link="LLEG_LINK2"/>
    <child link="LLEG_LINK3"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.034907" upper="2.617994" effort="300" velocity="5"/>
  </joint>
  <joint name="LLEG_JOINT4" type="revolute">
    <parent link="LLEG_LINK3"/>
    <child link="LLEG_LINK4"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.308997" upper="0.733038" effort="250" velocity="5"/>
  </joint>
  <joint name="LLEG_JOINT5" type="revolute">
    <parent link="LLEG_LINK4"/>
    <child link="LLEG_LINK5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.610865" upper="0.349066" effort="150" velocity="4"/>
  </joint>
  <link name="LLEG_LINK0">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0013" ixy="0" ixz="0" iyy="0.0013" iyz="0" izz="0.00125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
    </visual>
  </link>
  <link name="LLEG_LINK1">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00181" ixy="0" ixz="0" iyy="0.00221" iyz="0" izz="0.00202"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.11 0.09 0.1"/></geometry>
    </visual>
  </link>
  <link name="LLEG_LINK2">
    <inertial>
      <origin xyz="0 0.005 -0.13" rpy="0 0 0"/>
      <mass value="4.2"/>
      <inertia ixx="0.035735" ixy="0" ixz="0" iyy="0.03654" iyz="0" izz="0.009275"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.11 0.3"/></geometry>
    </visual>
  </link>
  <link name="LLEG_LINK3">
    <inertial>
      <origin xyz="0.005 0 -0.12" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.021255" ixy="0" ixz="0" iyy="0.0216667" iyz="0" izz="0.00392167"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.1 0.09 0.3"/></geometry>
    </visual>
  </link>
  <link name="LLEG_LINK4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00049" ixy="0" ixz="0" iyy="0.00049" iyz="0" izz="0.00049"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.07 0.07 0.07"/></geometry>
    </visual>
  </link>
  <link name="LLEG_LINK5">
    <inertial>
      <origin xyz="0.012 0.002 -0.075" rpy="0 0 0"/>
      <mass value="1.6"/>
      <inertia ixx="0.00309333" ixy="0" ixz="0" iyy="0.00753333" iyz="0" izz="0.00966667"/>
    </inertial>
    <visual>
      <origin xyz="0.015 0 -0.09" rpy="0 0 0"/>
      <geometry><box size="0.23 0.14 0.03"/></geometry>
    </visual>
  </link>
  <!-- left sole centre, on the ground at half-sitting; z up, x forward -->
  <link name="left_sole"/>
  <joint name="L_FOOT_FIXED" type="fixed">
    <parent link="LLEG_LINK5"/>
    <child link="left_sole"/>
    <origin xyz="0 0 -0.105" rpy="0 0 0"/>
  </joint>

  <!-- ================= chest ================= -->
  <joint name="CHEST_JOINT0" type="revolute">
    <parent link="BODY"/>
    <child link="CHEST_LINK0"/>
    <origin xyz="0.032 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785398" upper="0.785398" effort="200" velocity="3"/>
  </joint>
  <link name="CHEST_LINK0">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00172" ixy="0" ixz="0" iyy="0.00172" iyz="0" izz="0.00216"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
    </visual>
  </link>
  <joint name="CHEST_JOINT1" type="revolute">
    <parent link="CHEST_LINK0"/>
    <child link="CHEST_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.087266" upper="1.047198" effort="300" velocity="3"/>
  </joint>
  <link name="CHEST_LINK1">
    <inertial>
      <origin xyz="-0.075 0 0.12" rpy="0 0 0"/>
      <mass value="10.5"/>
      <inertia ixx="0.19215" ixy="0" ixz="0" iyy="0.1575" iyz="0" izz="0.19215"/>
    </inertial>
    <visual>
      <origin xyz="-0.06 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.3 0.36 0.3"/></geometry>
    </visual>
  </link>
  <!-- chest frame, on the chest link (sternum height) -->
  <link name="chest"/>
  <joint name="CHEST_FIXED" type="fixed">
    <parent link="CHEST_LINK1"/>
    <child link="chest"/>
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
  </joint>

  <!-- ================= head ================= -->
  <joint name="HEAD_JOINT0" type="revolute">
    <parent link="CHEST_LINK1"/>
    <child link="HEAD_LINK0"/>
    <origin xyz="0 0 0.16" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.785398" upper="0.785398" effort="30" velocity="4"/>
  </joint>
  <link name="HEAD_LINK0">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000357292" ixy="0" ixz="0" iyy="0.000357292" iyz="0" izz="0.00030625"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
    </visual>
  </link>
  <joint name="HEAD_JOINT1" type="revolute">
    <parent link="HEAD_LINK0"/>
    <child link="HEAD_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.279253" upper="0.785398" effort="30" velocity="4"/>
  </joint>
  <link name="HEAD_LINK1">
    <inertial>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0150833" ixy="0" ixz="0" iyy="0.0166667" iyz="0" izz="0.0150833"/>
    </inertial>
    <visual>
      <origin xyz="0.01 0 0.25" rpy="0 0 0"/>
      <geometry><box size="0.2 0.18 0.18"/></geometry>
    </visual>
  </link>
  <!-- head centre -->
  <link name="head"/>
  <joint name="HEAD_FIXED" type="fixed">
    <parent link="HEAD_LINK1"/>
    <child link="head"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
  <!-- camera at the front of the head; optical convention: z forward, x right, y down -->
  <link name="head_camera"/>
  <joint name="CAMERA_FIXED" type="fixed">
    <parent link="HEAD_LINK1"/>
    <child link="head_camera"/>
    <origin xyz="0.11 0 0.25" rpy="-1.5707963267949 0 -1.5707963267949"/>
  </joint>

  <!-- ================= right arm ================= -->
  <joint name="RARM_JOINT0" type="revolute">
    <parent link="CHEST_LINK1"/>
    <child link="RARM_LINK0"/>
    <origin xyz="0.008 -0.25 0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141593" upper="3.141593" effort="150" velocity="4"/>
  </joint>
  <joint name="RARM_JOINT1" type="revolute">
    <parent link="RARM_LINK0"/>
    <child link="RARM_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.658063" upper="0.174533" effort="150" velocity="4"/>
  </joint>
  <joint name="RARM_JOINT2" type="revolute">
    <parent link="RARM_LINK1"/>
    <child link="RARM_LINK2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.408554" upper="2.408554" effort="100" velocity="4"/>
  </joint>
  <joint name="RARM_JOINT3" type="revolute">
    <parent link="RARM_LINK2"/>
    <child link="RARM_LINK3"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.408554" upper="0" effort="100" velocity="4"/>
  </joint>
  <joint name="RARM_JOINT4" type="revolute">
    <parent link="RARM_LINK3"/>
    <child link="RARM_LINK4"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.408554" upper="2.408554" effort="60" velocity="5"/>
  </joint>
  <joint name="RARM_JOINT5" type="revolute">
    <parent link="RARM_LINK4"/>
    <child link="RARM_LINK5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="60" velocity="5"/>
  </joint>
  <joint name="RARM_JOINT6" type="revolute">
    <parent link="RARM_LINK5"/>
    <child link="RARM_LINK6"/>
    <origin xyz="0 -0.02 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.9" effort="20" velocity="3"/>
  </joint>
  <link name="RARM_LINK0">
    <inertial>
      <origin xyz="0 -0.01 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.00117" ixy="0" ixz="0" iyy="0.00117" iyz="0" izz="0.001125"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.01 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK1">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.000746667" ixy="0" ixz="0" iyy="0.000746667" iyz="0" izz="0.000746667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK2">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00907917" ixy="0" ixz="0" iyy="0.00907917" iyz="0" izz="0.002025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.22"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK3">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.00487667" ixy="0" ixz="0" iyy="0.00487667" iyz="0" izz="0.00088"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.22"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00036" ixy="0" ixz="0" iyy="0.00036" iyz="0" izz="0.00036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK5">
    <inertial>
      <origin xyz="0 0.005 -0.07" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000866667" ixy="0" ixz="0" iyy="0.000704167" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual>
      <origin xyz="0 0.005 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.05 0.08 0.12"/></geometry>
    </visual>
  </link>
  <link name="RARM_LINK6">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000121667" ixy="0" ixz="0" iyy="0.000121667" iyz="0" izz="3e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.08"/></geometry>
    </visual>
  </link>
  <!-- right tool point in the gripper, 0.17 m below the wrist pitch joint -->
  <link name="right_hand"/>
  <joint name="R_TOOL_FIXED" type="fixed">
    <parent link="RARM_LINK5"/>
    <child link="right_hand"/>
    <origin xyz="0 0 -0.17" rpy="0 0 0"/>
  </joint>

  <!-- ================= left arm ================= -->
  <joint name="LARM_JOINT0" type="revolute">
    <parent link="CHEST_LINK1"/>
    <child link="LARM_LINK0"/>
    <origin xyz="0.008 0.25 0.18" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141593" upper="3.141593" effort="150" velocity="4"/>
  </joint>
  <joint name="LARM_JOINT1" type="revolute">
    <parent link="LARM_LINK0"/>
    <child link="LARM_LINK1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.174533" upper="1.658063" effort="150" velocity="4"/>
  </joint>
  <joint name="LARM_JOINT2" type="revolute">
    <parent link="LARM_LINK1"/>
    <child link="LARM_LINK2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.408554" upper="2.408554" effort="100" velocity="4"/>
  </joint>
  <joint name="LARM_JOINT3" type="revolute">
    <parent link="LARM_LINK2"/>
    <child link="LARM_LINK3"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.408554" upper="0" effort="100" velocity="4"/>
  </joint>
  <joint name="LARM_JOINT4" type="revolute">
    <parent link="LARM_LINK3"/>
    <child link="LARM_LINK4"/>
    <origin xyz="0 0 -0.25" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.408554" upper="2.408554" effort="60" velocity="5"/>
  </joint>
  <joint name="LARM_JOINT5" type="revolute">
    <parent link="LARM_LINK4"/>
    <child link="LARM_LINK5"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.570796" upper="1.570796" effort="60" velocity="5"/>
  </joint>
  <joint name="LARM_JOINT6" type="revolute">
    <parent link="LARM_LINK5"/>
    <child link="LARM_LINK6"/>
    <origin xyz="0 0.02 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="0.9" effort="20" velocity="3"/>
  </joint>
  <link name="LARM_LINK0">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.00117" ixy="0" ixz="0" iyy="0.00117" iyz="0" izz="0.001125"/>
    </inertial>
    <visual>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK1">
    <inertial>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="0.000746667" ixy="0" ixz="0" iyy="0.000746667" iyz="0" izz="0.000746667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.03" rpy="0 0 0"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK2">
    <inertial>
      <origin xyz="0 0 -0.12" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00907917" ixy="0" ixz="0" iyy="0.00907917" iyz="0" izz="0.002025"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.22"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK3">
    <inertial>
      <origin xyz="0 0 -0.1" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.00487667" ixy="0" ixz="0" iyy="0.00487667" iyz="0" izz="0.00088"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.22"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK4">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.00036" ixy="0" ixz="0" iyy="0.00036" iyz="0" izz="0.00036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.06"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK5">
    <inertial>
      <origin xyz="0 -0.005 -0.07" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000866667" ixy="0" ixz="0" iyy="0.000704167" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.005 -0.07" rpy="0 0 0"/>
      <geometry><box size="0.05 0.08 0.12"/></geometry>
    </visual>
  </link>
  <link name="LARM_LINK6">
    <inertial>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000121667" ixy="0" ixz="0" iyy="0.000121667" iyz="0" izz="3e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><box size="0.03 0.03 0.08"/></geometry>
    </visual>
  </link>
  <!-- left tool point in the gripper, 0.17 m below the wrist pitch joint -->
  <link name="left_hand"/>
  <joint name="L_TOOL_FIXED" type="fixed">
    <parent link="LARM_LINK5"/>
    <child link="left_hand"/>
    <origin xyz="0 0 -0.17" rpy="0 0 0"/>
  </joint>

</robot>
