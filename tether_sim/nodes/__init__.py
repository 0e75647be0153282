"""ROS 2 nodes of tether_sim: thin rclpy adapters around the physics core.

``simulator`` (time authority, lockstep with the density source),
``density_model`` (atmosphere authority), ``monitor`` (horizontal crossings,
diagnostics) and ``bringup`` (all of them in one process).  Topic names and
QoS profiles live in :mod:`tether_sim.nodes.qos`; parameter declaration and
validation from the schema in :mod:`tether_sim.nodes.params`.

Importing this package does not import rclpy; the node modules do.
"""
