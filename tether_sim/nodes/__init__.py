"""ROS 2 nodes of tether_sim: thin rclpy adapters around the physics core and the protocol logic.

One module per node: ``simulator`` (time authority, lockstep with the density source and the
controller), ``density_model`` (atmosphere authority), ``monitor`` (horizontal crossings, slack,
out-of-plane angle, diagnostics), ``controller`` (reel-rate commands of a control law), ``scene``
(the 3D MarkerArray scene), ``foxglove_bridge`` (the Foxglove WebSocket server), ``recorder`` (MCAP
bags) and ``replay`` (bags back onto their topics); ``bringup`` runs several of them in one process.
The ROS-free logic of the simulator, monitor, controller, recorder, scene and foxglove_bridge lives in
the module of the same name under :mod:`tether_sim.protocol` (the density model's is the core's
:mod:`tether_sim.core.density`, the replay's the bag reader of :mod:`tether_sim.bag`).
QoS profiles come from :mod:`tether_sim.nodes.qos` (derived from :mod:`tether_sim.topics`);
parameters are declared and validated from the schema by :mod:`tether_sim.nodes.params`.

Importing this package does not import rclpy; the node modules do.
"""
