<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>isoglide_ros</name>
  <version>0.1.0</version>
  <description>
    ROS 2 nodes and model code for the IsoGlide T3 translational parallel robot:
    inverse geometry, rigid-body dynamics, ruckig trajectories and a simulator.
  </description>
  <maintainer email="isoglide@example.com">isoglide_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- robot_state_node and launch/description.launch.py (doc/description.md) -->
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!--
    ruckig: the ROS package `ruckig` (ros-$ROS_DISTRO-ruckig) is the C++ library
    without Python bindings, and Debian/Ubuntu ship no python3-ruckig. The Python
    module comes from the PyPI wheel `ruckig`, so we use a pip-backed rosdep key
    named after rosdep's `python3-<name>-pip` convention. rosdistro does not define it:
    rosdep/isoglide_ros.yaml does (README: how to add it as a rosdep source).
  -->
  <exec_depend>python3-ruckig-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-toppra-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
