"""Boundaries of the package: the ROS-free core loads no ROS, the CLI has no import cycle or side effects."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import tether_sim

# Everything outside tether_sim.nodes is a plain library (or the offline CLI on top of it).
CORE = sorted(m.name for m in pkgutil.walk_packages(tether_sim.__path__, "tether_sim.")
              if not m.name.startswith("tether_sim.nodes"))


def test_the_core_modules_are_found():
    assert {"tether_sim.simulation", "tether_sim.schema", "tether_sim.physics", "tether_sim.cli"} <= set(CORE)


def test_importing_the_core_loads_no_rclpy():
    """One child interpreter imports every core module (and runs the CLI's parser) and checks sys.modules."""
    code = ("import sys, importlib\n"
            f"for m in {CORE!r}: importlib.import_module(m)\n"
            "from tether_sim.cli import build_parser\n"
            "build_parser()\n"
            "ros = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl_interfaces', 'rosidl_runtime_py',"
            " 'std_msgs', 'geometry_msgs', 'sensor_msgs'))\n"
            "assert not ros, ros\n"
            "print('ok', len(sys.modules))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("ok")
