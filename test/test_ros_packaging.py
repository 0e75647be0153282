"""ROS packaging: colcon build into a temporary directory, the ament index, the launch file, the descriptors."""

from __future__ import annotations

import ast
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO

from tether_sim.config.schema import PARAMS

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`

COLCON = Path(sys.executable).with_name("colcon")
EXECUTABLES = ("simulator", "density_model", "monitor", "bringup", "scene")
INSTALLED = EXECUTABLES + ("foxglove_bridge",)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """``colcon build`` of a copy of the package; returns the install base."""
    if not COLCON.exists():
        pytest.skip("colcon is not installed next to this Python")
    tmp = tmp_path_factory.mktemp("colcon")
    src = tmp / "src" / "tether_sim"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.egg-info")
    for name in ("setup.py", "setup.cfg", "package.xml"):
        (src / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, src / name)
    for name in ("tether_sim", "resource", "msg_configs", "launch", "urdf", "foxglove", "rviz"):
        shutil.copytree(REPO / name, src / name, ignore=ignore)
    env = dict(os.environ, PATH=f"{COLCON.parent}{os.pathsep}{os.environ.get('PATH', '')}")
    cmd = [str(COLCON), "--log-base", str(tmp / "log"), "build", "--base-paths", str(tmp / "src"),
           "--build-base", str(tmp / "build"), "--install-base", str(tmp / "install")]
    done = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "Unknown distribution option" not in done.stdout + done.stderr  # e.g. tests_require
    return tmp / "install"


def test_colcon_layout_and_ament_index(colcon_install, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    prefix = colcon_install / "tether_sim"
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    assert Path(get_package_prefix("tether_sim")) == prefix
    share = Path(get_package_share_directory("tether_sim"))
    assert (share / "package.xml").is_file()
    assert (share / "msg_configs" / "paper_fig4.yaml").is_file()
    assert (share / "launch" / "tether_sim.launch.py").is_file()
    assert (share / "urdf" / "tether_sim.urdf").is_file()
    assert (share / "foxglove" / "tether_sim_layout.json").is_file()
    assert (share / "rviz" / "tether_sim.rviz").is_file()
    for exe in INSTALLED:
        path = prefix / "lib" / "tether_sim" / exe
        assert path.is_file() and os.access(path, os.X_OK), path


def test_installed_executable_runs(colcon_install, ros_env):
    """The installed ``simulator`` script runs from the install tree (here: rejects a bad parameter)."""
    prefix = colcon_install / "tether_sim"
    site = next(prefix.glob("lib/python3*/site-packages"))
    env = dict(ros_env, AMENT_PREFIX_PATH=str(prefix), PYTHONPATH=str(site))
    done = subprocess.run([str(prefix / "lib" / "tether_sim" / "simulator"), "--ros-args", "-p", "orbits:=-1.0"],
                          env=env, capture_output=True, text=True, timeout=60, cwd=prefix)
    assert done.returncode == 2, done.stdout + done.stderr
    assert "orbits" in done.stderr


def test_launch_file_compiles():
    """launch_ros is not installed here: the launch file must at least compile and name every executable."""
    path = REPO / "launch" / "tether_sim.launch.py"
    text = path.read_text()
    tree = ast.parse(text, filename=str(path))
    compile(tree, str(path), "exec")
    funcs = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    assert "generate_launch_description" in funcs
    strings = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}
    assert set(EXECUTABLES) <= strings


def test_descriptors_from_schema():
    """Every schema parameter gets a typed descriptor with its unit and (where ROS can say it) its range."""
    from rcl_interfaces.msg import ParameterType

    from tether_sim.nodes.params import descriptor

    for p in PARAMS:
        d = descriptor(p)
        assert d.name == p.name and p.description in d.description
        if p.unit:
            assert f"[{p.unit}]" in d.description
        want = {float: ParameterType.PARAMETER_DOUBLE, int: ParameterType.PARAMETER_INTEGER,
                bool: ParameterType.PARAMETER_BOOL, str: ParameterType.PARAMETER_STRING}[p.type]
        assert d.type == want
        nan_default = isinstance(p.default, float) and math.isnan(p.default)
        if p.type is float and p.minimum is not None and not nan_default:
            assert d.floating_point_range[0].from_value == p.minimum
        if p.type is float and p.maximum is not None and not nan_default:
            assert d.floating_point_range[0].to_value == p.maximum
        if p.type is int:
            assert d.integer_range[0].from_value == p.minimum


def test_density_node_and_monitor_load_no_numba():
    """The density node and the monitor need no compiled kernels (a fast start)."""
    import subprocess
    import sys

    code = ("import sys, tether_sim.nodes.density_model, tether_sim.nodes.monitor; "
            "print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr


def test_rviz_config_shows_the_urdf_and_the_scene():
    """rviz/tether_sim.rviz: fixed frame = the URDF's root link, the model from /robot_description, the scene topic."""
    import xml.etree.ElementTree as ET

    import yaml

    from tether_sim import topics

    cfg = yaml.safe_load((REPO / "rviz" / "tether_sim.rviz").read_text())
    manager = cfg["Visualization Manager"]
    root_links = {j.find("parent").get("link") for j in ET.parse(REPO / "urdf" / "tether_sim.urdf").iter("joint")} - {
        j.find("child").get("link") for j in ET.parse(REPO / "urdf" / "tether_sim.urdf").iter("joint")}
    assert manager["Global Options"]["Fixed Frame"] in root_links == {"lvlh"}
    displays = {d["Class"]: d for d in manager["Displays"]}
    assert displays["rviz_default_plugins/RobotModel"]["Description Topic"]["Value"] == "/robot_description"
    assert displays["rviz_default_plugins/MarkerArray"]["Topic"]["Value"] == topics.SCENE

