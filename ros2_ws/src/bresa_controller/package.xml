<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bresa_controller</name>
  <version>0.1.0</version>
  <description>Bresa's control loop: minor actions, reflex check with the safety critic, Cartesian impedance.</description>
  <maintainer email="bresa@example.org">Bresa developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>bresa_core</exec_depend>
  <exec_depend>bresa_msgs_py</exec_depend>
  <exec_depend>bresa_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
