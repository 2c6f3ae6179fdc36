<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bresa_core</name>
  <version>0.1.0</version>
  <description>Bresa's fast loop and what it runs on: the control loop, the reflex, the robot model, the impedance law.</description>
  <maintainer email="bresa@example.org">Bresa developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>bresa_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-torch</exec_depend>  <!-- the critic file (critic_file) -->
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>example-robot-data</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
