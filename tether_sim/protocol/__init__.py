"""The ROS-free logic of every node, one module per node, named after it."""
