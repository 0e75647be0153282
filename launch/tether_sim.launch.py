"""Launch the tether_sim pipeline on a ROS 2 install (Humble, Jazzy, Kilted).

::

    ros2 launch tether_sim tether_sim.launch.py
    ros2 launch tether_sim tether_sim.launch.py scenario:=/path/to/scenario.yaml single_process:=true
    ros2 launch tether_sim tether_sim.launch.py discovery_range:=SUBNET   # multi-machine

Arguments: ``scenario`` (a ROS 2 parameter file, default the packaged Fig. 4
scenario), ``single_process`` (true: the ``bringup`` executable, all nodes on one
executor; false: one process per node), ``discovery_range`` (LOCALHOST by default:
nothing leaves the loopback interface), ``robot_state_publisher`` (true by default:
robot_state_publisher with the installed ``urdf/tether_sim.urdf`` turns
``/tether/joint_states`` into TF, so RViz with fixed frame ``lvlh`` shows the tether swinging).
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description() -> LaunchDescription:
    default_scenario = os.path.join(get_package_share_directory("tether_sim"), "msg_configs", "paper_fig4.yaml")
    with open(os.path.join(get_package_share_directory("tether_sim"), "urdf", "tether_sim.urdf")) as f:
        robot_description = f.read()
    scenario = LaunchConfiguration("scenario")
    single = LaunchConfiguration("single_process")
    separate = [
        Node(package="tether_sim", executable=exe, name=exe, parameters=[scenario], output="screen",
             condition=UnlessCondition(single))
        for exe in ("simulator", "density_model", "monitor", "scene")
    ]
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value=default_scenario,
                              description="ROS 2 parameter file of the scenario"),
        DeclareLaunchArgument("single_process", default_value="false",
                              description="true: all nodes in one process (bringup)"),
        DeclareLaunchArgument("robot_state_publisher", default_value="true",
                              description="true: robot_state_publisher publishes the URDF's TF from "
                                          "/tether/joint_states"),
        DeclareLaunchArgument("discovery_range", default_value="LOCALHOST",
                              description="ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST, SUBNET, SYSTEM_DEFAULT or OFF"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", LaunchConfiguration("discovery_range")),
        *separate,
        # no name= here: a node-name remapping would rename every node of the process
        Node(package="tether_sim", executable="bringup", parameters=[scenario], output="screen",
             condition=IfCondition(single)),
        # URDF -> TF (root link lvlh); the joint states carry sim time, so it follows /clock
        Node(package="robot_state_publisher", executable="robot_state_publisher", name="robot_state_publisher",
             output="screen", parameters=[{"robot_description": robot_description, "use_sim_time": True}],
             remappings=[("joint_states", "/tether/joint_states")],
             condition=IfCondition(LaunchConfiguration("robot_state_publisher"))),
    ])
