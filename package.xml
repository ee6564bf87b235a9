<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dula_deba_ros</name>
  <version>0.1.0</version>
  <description>
    RULA and REBA ergonomic scoring, their differentiable neural surrogates DULA and DEBA,
    and ergonomic posture optimization for human-robot collaboration on ROS 2.
  </description>
  <maintainer email="maintainer@dula-deba.invalid">dula_deba_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS client library, messages and the ament resource index used at run time. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>

  <!-- Scientific Python stack (system packages on Debian and Ubuntu). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- Rigid-body kinematics: the released ROS package of Pinocchio. -->
  <exec_depend>pinocchio</exec_depend>

  <!-- PyTorch: `python3-torch` is the rosdep key in ros/rosdistro (python.yaml, maps to the
       Debian/Ubuntu python3-torch system package); the older `python3-pytorch-pip` key is
       scheduled for removal there. There is no `python3-torch-pip` key. -->
  <exec_depend>python3-torch</exec_depend>

  <!-- rosbags is on PyPI only; this pip key is not in the default rosdep database, so resolve it
       with a local rosdep source or install the pinned requirements.txt. -->
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
