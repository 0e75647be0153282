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
  <!-- rosdep keys (rosdistro rosdep/python.yaml) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-websockets</exec_depend>
  <!-- No rosdep key exists for mcap, mcap-ros2-support, pymsis, foxglove-sdk, control (python-control),
       slycot, highspy nor dask[distributed] (optional: sweep workers): on a ROS install, after rosdep,
       `python3 -m pip install -r requirements.txt` installs them (docs/troubleshooting.md). -->
  <!-- robot_state_publisher is optional: the launch file uses it when it is installed (/robot_description,
       /tf for RViz) and says so in one line when it is not. -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-rosbags-pip</test_depend>
  <test_depend>python3-lxml</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
