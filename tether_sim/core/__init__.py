"""The physics core (no ROS): the paper's equations, density, orbit, integrators, the run."""
