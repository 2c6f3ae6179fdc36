<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bresa_agent</name>
  <version>0.1.0</version>
  <description>Bresa's decision loop: SAC task policy, DDPG recovery policy, safety critic, training and evaluation.</description>
  <maintainer email="bresa@example.org">Bresa developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>bresa_sim</exec_depend>
  <exec_depend>bresa_controller</exec_depend>
  <exec_depend>bresa_core</exec_depend>
  <exec_depend>bresa_msgs_py</exec_depend>
  <exec_depend>bresa_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>  <!-- bench executor pings with the controller's joint state -->
  <exec_depend>geometry_msgs</exec_depend>  <!-- faults.link relays the driver's wrench -->
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>  <!-- bresa faults: hostile messages from each type's introspection -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-scipy</exec_depend>  <!-- numba's np.dot calls its BLAS (sac_explicit); seed_stats' bootstrap -->
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-sqlalchemy</exec_depend>
  <exec_depend>python3-argcomplete</exec_depend>  <!-- bresa's tab completion -->
  <!-- no rosdep key; pip installs them from the repository's requirements.txt and requirements-extras.txt: gymnasium, tensorboardX, mcap; stable-baselines3 (bench), optuna, ray, imageio (extras) -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
