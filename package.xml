<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>tether_sim</name>
  <version>0.1.0</version>
  <description>In-plane libration of a tethered subsatellite in low Earth orbit driven by the day/night
    atmospheric density difference (resonance by density variation): simulator, density-model and monitor
    nodes, MCAP recorder and player, offline CLI.</description>
  <maintainer email="tether-sim@example.com">tether_sim developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/tether_sim.launch.py (ROS installs only) -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>
  <exec_depend>python3-mcap-ros2-support-pip</exec_depend>
  <exec_depend>python3-pymsis-pip</exec_depend>
  <exec_depend>python3-dask-distributed-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-control-pip</exec_depend>
  <exec_depend>python3-slycot-pip</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- the URDF for robot_state_publisher / RViz (launch file) -->
  <exec_depend>robot_state_publisher</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-websockets</test_depend>
  <test_depend>python3-lxml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
