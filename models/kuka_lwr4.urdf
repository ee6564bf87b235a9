<?xml version="1.0"?>
<!--
  KUKA LWR 4 (7-DOF), written from its published kinematic parameters for dula_deba_ros.

  Kinematics (DH: all a = 0, alpha alternating +-90 deg, d = 0.3105, 0, 0.4, 0, 0.39, 0,
  0.078 m): base to shoulder axis A2 0.3105 m (0.11 m base + 0.2005 m; often rounded to
  0.31 m), A2 to elbow axis A4 0.4 m, A4 to wrist axis A6 0.39 m, A6 to flange 0.078 m. At
  q = 0 the arm points straight up and the flange (frame lwr_tool) is at z = 1.1785 m.
  Axes at q = 0: A1, A3, A5, A7 about +z; A2 and A6 about -y; A4 about +y.
  Position limits +-170, +-120, +-170, +-120, +-170, +-120, +-170 deg. Velocity limits
  (110, 110, 128, 128, 204, 184, 184 deg/s) and efforts (176, 176, 100, 100, 100, 38, 38 N m)
  as in the CentroEPiaggio URDF.
  Cross-checked against two public URDFs of the robot: CentroEPiaggio/kuka-lwr
  (lwr_description/model/kuka_lwr.urdf.xacro) and kuka-isir/rtt_lwr
  (lwr_description/urdf/lwr.urdf.xacro), which agree on these lengths, axes and limits.
  Inertial values are plain cylinders (about 2 kg per link): enough for Pinocchio and RViz,
  not for dynamics. Visuals and collisions are cylinders (no meshes).
-->
<robot name="kuka_lwr4">
  <material name="kuka_orange">
    <color rgba="1.0 0.42 0.04 1.0"/>
  </material>
  <material name="kuka_grey">
    <color rgba="0.5 0.5 0.5 1.0"/>
  </material>
  <link name="lwr_base_link">
    <inertial>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00381667" ixy="0" ixz="0" iyy="0.00381667" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.11"/>
      </geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.055" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.11"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_1" type="revolute">
    <parent link="lwr_base_link"/>
    <child link="lwr_link_1"/>
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="176" velocity="1.919862"/>
  </joint>
  <link name="lwr_link_1">
    <inertial>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00850004" ixy="0" ixz="0" iyy="0.00850004" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2005"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.10025" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2005"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_2" type="revolute">
    <parent link="lwr_link_1"/>
    <child link="lwr_link_2"/>
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094395102" upper="2.094395102" effort="176" velocity="1.919862"/>
  </joint>
  <link name="lwr_link_2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00846667" ixy="0" ixz="0" iyy="0.00846667" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_3" type="revolute">
    <parent link="lwr_link_2"/>
    <child link="lwr_link_3"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="100" velocity="2.234021"/>
  </joint>
  <link name="lwr_link_3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00846667" ixy="0" ixz="0" iyy="0.00846667" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_4" type="revolute">
    <parent link="lwr_link_3"/>
    <child link="lwr_link_4"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395102" upper="2.094395102" effort="100" velocity="2.234021"/>
  </joint>
  <link name="lwr_link_4">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00846667" ixy="0" ixz="0" iyy="0.00846667" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.2"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_5" type="revolute">
    <parent link="lwr_link_4"/>
    <child link="lwr_link_5"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="100" velocity="3.560472"/>
  </joint>
  <link name="lwr_link_5">
    <inertial>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00781667" ixy="0" ixz="0" iyy="0.00781667" iyz="0" izz="0.0036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.19"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.095" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.19"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_6" type="revolute">
    <parent link="lwr_link_5"/>
    <child link="lwr_link_6"/>
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094395102" upper="2.094395102" effort="38" velocity="3.211406"/>
  </joint>
  <link name="lwr_link_6">
    <inertial>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001407" ixy="0" ixz="0" iyy="0.001407" iyz="0" izz="0.0018"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.078"/>
      </geometry>
      <material name="kuka_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.039" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.078"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_joint_7" type="revolute">
    <parent link="lwr_link_6"/>
    <child link="lwr_link_7"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="38" velocity="3.211406"/>
  </joint>
  <link name="lwr_link_7">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0.000186667" ixy="0" ixz="0" iyy="0.000186667" iyz="0" izz="0.00036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.02"/>
      </geometry>
      <material name="kuka_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.04" length="0.02"/>
      </geometry>
    </collision>
  </link>
  <joint name="lwr_tool_joint" type="fixed">
    <parent link="lwr_link_7"/>
    <child link="lwr_tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="lwr_tool"/>
</robot>
