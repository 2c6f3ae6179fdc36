<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bresa_msgs_py</name>
  <version>0.1.0</version>
  <description>The Bresa graph's contract: topic names, QoS and typed conversions on bresa_interfaces and standard ROS 2 interfaces.</description>
  <maintainer email="bresa@example.org">Bresa developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>bresa_interfaces</exec_depend>  <!-- the events' typed messages -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
