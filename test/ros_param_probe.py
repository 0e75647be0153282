"""Child of test_ros_param_files.py: how rcl types a parameter file.

``python ros_param_probe.py FILE`` starts one node with ``--params-file FILE`` that declares every
override automatically, and prints ``{name: [ROS type, repr(value)]}`` as one JSON line.
"""

import json
import sys

import rclpy
from rclpy.node import Node

rclpy.init(args=["probe", "--ros-args", "--params-file", sys.argv[1]])
node = Node("probe", automatically_declare_parameters_from_overrides=True)
print(json.dumps({name: [p.type_.name, repr(p.value)] for name, p in node._parameters.items()}))  # noqa: SLF001
node.destroy_node()
rclpy.shutdown()
