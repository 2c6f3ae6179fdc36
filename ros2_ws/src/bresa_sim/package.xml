<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bresa_sim</name>
  <version>0.1.0</version>
  <description>Bresa's simulated tasks: the 2-D navigation CMDP and the MuJoCo Franka maze.</description>
  <maintainer email="bresa@example.org">Bresa developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>bresa_core</exec_depend>
  <exec_depend>bresa_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>  <!-- render_mode="rgb_array" -->
  <exec_depend>pinocchio</exec_depend>
  <!-- no rosdep key; pip installs them from the repository's requirements.txt: mujoco, gymnasium -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
