"""Launch the tether_sim pipeline on a ROS 2 install (Humble, Jazzy, Kilted).

::

    ros2 launch tether_sim tether_sim.launch.py
    ros2 launch tether_sim tether_sim.launch.py scenario:=/path/to/scenario.yaml single_process:=true
    ros2 launch tether_sim tether_sim.launch.py discovery_range:=SUBNET   # multi-machine

Arguments: ``scenario`` (a ROS 2 parameter file, default the packaged Fig. 4 scenario),
``single_process`` (true: the ``bringup`` executable, all nodes on one executor; false: one process
per node), ``discovery_range`` (LOCALHOST by default: nothing leaves the loopback interface; set as
``ROS_AUTOMATIC_DISCOVERY_RANGE`` on Jazzy and later and as ``ROS_LOCALHOST_ONLY`` on Humble, which
knows only that one), ``robot_state_publisher`` (true by default: when the package is installed,
robot_state_publisher with the installed ``urdf/tether_sim.urdf`` turns ``/tether/joint_states`` into
TF, so RViz with fixed frame ``lvlh`` shows the tether swinging; when it is not installed the launch
says so in one line and goes on without it).

No failure leaves a node behind: when any tether_sim process exits (a refused parameter, the end of
a ``bringup --exit-when-done``, a crash) the whole launch shuts down, which ends the others; and every
tether_sim process ends itself if the launch process dies (``TETHER_SIM_EXIT_WITH_PARENT``, see
:mod:`tether_sim.nodes.runner`).
"""

import os

from ament_index_python.packages import PackageNotFoundError, get_package_prefix, get_package_share_directory
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, SetEnvironmentVariable, Shutdown
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchContext, LaunchDescription

LEGACY_DISTROS = ("foxy", "galactic", "humble", "iron")
"""Distros whose middleware reads ROS_LOCALHOST_ONLY (as tether_sim.rosenv; repeated so the file stands alone)."""
PIPELINE = ("simulator", "density_model", "monitor", "scene")


def _true(context: LaunchContext, name: str) -> bool:
    return LaunchConfiguration(name).perform(context).strip().lower() in ("true", "1", "yes", "on")


def _environment(context: LaunchContext) -> list:
    """The loopback (or chosen) discovery setting in the variable(s) this distro reads."""
    rng = LaunchConfiguration("discovery_range").perform(context).strip().upper()
    actions = [SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", rng),
               SetEnvironmentVariable("TETHER_SIM_EXIT_WITH_PARENT", "1")]
    if os.environ.get("ROS_DISTRO", "").strip().lower() in LEGACY_DISTROS:
        actions.append(SetEnvironmentVariable("ROS_LOCALHOST_ONLY", "1" if rng == "LOCALHOST" else "0"))
    return actions


def _robot_state_publisher(context: LaunchContext) -> list:
    """robot_state_publisher when asked for and installed; one log line when it is not installed."""
    if not _true(context, "robot_state_publisher"):
        return []
    try:
        get_package_prefix("robot_state_publisher")
    except (PackageNotFoundError, LookupError, ValueError):
        return [LogInfo(msg="robot_state_publisher is not installed: running without it (no /tf from the URDF; "
                            "install ros-<distro>-robot-state-publisher for RViz's tether model)")]
    with open(os.path.join(get_package_share_directory("tether_sim"), "urdf", "tether_sim.urdf")) as f:
        robot_description = f.read()
    # URDF -> TF (root link lvlh); the joint states carry sim time, so it follows /clock
    return [Node(package="robot_state_publisher", executable="robot_state_publisher", name="robot_state_publisher",
                 output="screen", parameters=[{"robot_description": robot_description, "use_sim_time": True}],
                 remappings=[("joint_states", "/tether/joint_states")])]


def _ends_the_launch(exe: str) -> list:
    return [Shutdown(reason=f"tether_sim {exe} exited")]


def generate_launch_description() -> LaunchDescription:
    default_scenario = os.path.join(get_package_share_directory("tether_sim"), "msg_configs", "paper_fig4.yaml")
    scenario = LaunchConfiguration("scenario")
    single = LaunchConfiguration("single_process")
    separate = [
        Node(package="tether_sim", executable=exe, name=exe, parameters=[scenario], output="screen",
             condition=UnlessCondition(single), on_exit=_ends_the_launch(exe))
        for exe in PIPELINE
    ]
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value=default_scenario,
                              description="ROS 2 parameter file of the scenario"),
        DeclareLaunchArgument("single_process", default_value="false",
                              description="true: all nodes in one process (bringup)"),
        DeclareLaunchArgument("robot_state_publisher", default_value="true",
                              description="true: robot_state_publisher publishes the URDF's TF from "
                                          "/tether/joint_states (skipped with one line when not installed)"),
        DeclareLaunchArgument("discovery_range", default_value="LOCALHOST",
                              description="LOCALHOST, SUBNET, SYSTEM_DEFAULT or OFF (Humble: LOCALHOST or not)"),
        OpaqueFunction(function=_environment),
        *separate,
        # no name= here: a node-name remapping would rename every node of the process
        Node(package="tether_sim", executable="bringup", parameters=[scenario], output="screen",
             condition=IfCondition(single), on_exit=_ends_the_launch("bringup")),
        OpaqueFunction(function=_robot_state_publisher),
    ])
