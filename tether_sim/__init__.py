"""tether_sim: libration of a tethered subsatellite driven by the day/night atmospheric density.

The physics core (:mod:`~tether_sim.core.physics`, :mod:`~tether_sim.core.density`,
:mod:`~tether_sim.core.integrators.taylor`, :mod:`~tether_sim.core.simulation`) has no ROS
import; the ROS 2 nodes live in :mod:`tether_sim.nodes`.
"""

__version__ = "0.1.0"
