"""The URDF (urdf/tether_sim.urdf): parses with the ROS URDF parser, joints = the JointState names, and its
kinematic chain puts the subsatellite where the scene draws it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import REPO

from tether_sim import topics
from tether_sim.protocol.scene import orbit_axes, subsatellite_position

URDF_PATH = REPO / "urdf" / "tether_sim.urdf"


@pytest.fixture(scope="module")
def robot():
    from urdf_parser_py.urdf import URDF  # urdfdom_py, the ROS 2 URDF parser for Python

    return URDF.from_xml_string(URDF_PATH.read_text(encoding="utf-8"))


def test_urdf_parses_and_joints_match_the_joint_states(robot):
    assert robot.name == "tether_sim"
    assert robot.get_root() == "lvlh"
    moving = [j for j in robot.joints if j.type != "fixed"]
    assert [j.name for j in moving] == list(topics.JOINT_NAMES)
    types = {j.name: j.type for j in moving}
    assert types == {"in_plane_libration": "revolute", "out_of_plane_libration": "revolute",
                     "tether_length": "prismatic"}
    for j in moving:
        assert j.limit is not None and j.limit.lower < j.limit.upper  # revolute/prismatic need limits
    # one chain lvlh -> ... -> subsatellite
    assert robot.get_chain("lvlh", "subsatellite", links=False) == list(topics.JOINT_NAMES)
    links = {link.name: link for link in robot.links}
    assert {"main_body", "tether", "subsatellite"} <= set(links)
    assert links["subsatellite"].inertial.mass == 20.0  # the schema's default mass_kg


def _rot(axis, angle: float) -> np.ndarray:
    """Rodrigues rotation matrix about unit ``axis`` by ``angle``."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def _fk(robot, q: dict[str, float]) -> np.ndarray:
    """Position of the subsatellite link in lvlh from the URDF's joints (origins have no rotation here)."""
    R, p = np.eye(3), np.zeros(3)
    for name in robot.get_chain("lvlh", "subsatellite", links=False):
        j = robot.joint_map[name]
        assert j.origin is None or np.allclose(j.origin.rpy, 0.0)
        p = p + R @ np.asarray(j.origin.xyz if j.origin else [0, 0, 0], float)
        if j.type == "revolute":
            R = R @ _rot(j.axis, q[name])
        elif j.type == "prismatic":
            p = p + R @ (np.asarray(j.axis, float) * q[name])
    return p


@pytest.mark.parametrize("theta, phi, length", [(0.0, 0.0, 1000.0), (1.067, 0.0, 1000.0), (-0.4, 0.3, 750.0),
                                                 (math.pi / 2, -0.2, 1200.0), (2.5, 0.0, 1000.0)])
def test_urdf_chain_matches_the_scene_geometry(robot, theta, phi, length):
    """URDF forward kinematics (in lvlh: x along the velocity, z nadir, y = -orbit normal) equals the scene's
    subsatellite position (in orbit_frame) seen in lvlh, at any Psi: 1e-9 m."""
    p_lvlh = _fk(robot, {"in_plane_libration": theta, "out_of_plane_libration": phi, "tether_length": length})
    for psi in (0.0, 0.7, 3.0):
        u_r, u_v, u_n = (np.array(v) for v in orbit_axes(psi))
        r = np.array(subsatellite_position(psi, theta, phi, length))
        assert np.allclose([r @ u_v, -(r @ u_n), -(r @ u_r)], p_lvlh, atol=1e-9)


def test_setup_installs_the_urdf():
    """setup.py installs urdf/*.urdf into share/tether_sim/urdf (the colcon build test checks the install)."""
    import ast

    tree = ast.parse((REPO / "setup.py").read_text())
    text = ast.unparse(tree)
    assert "share/{PACKAGE}/urdf" in text and "urdf/*.urdf" in text


def test_launch_file_runs_robot_state_publisher_on_the_installed_urdf():
    """launch_ros is not installed here: the launch file is checked as text (robot_state_publisher with the
    installed URDF as robot_description, the joint states remapped, sim time)."""
    import ast

    text = (REPO / "launch" / "tether_sim.launch.py").read_text()
    tree = ast.parse(text)
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert {"robot_state_publisher", "robot_description", "urdf", "tether_sim.urdf", "joint_states",
            topics.JOINT_STATES, "use_sim_time", "scene"} <= strings
