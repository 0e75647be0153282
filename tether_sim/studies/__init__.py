"""Studies on top of the core (no ROS): resonance maps, Floquet analysis, reel map, scans."""
