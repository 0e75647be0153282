"""The CLI and the nodes read a parameter file the same way (one reader, one rule).

Against real rcl (rclpy 9.1.2's rcl_yaml_param_parser): the typing of :func:`tether_sim.config.scenario.rcl_scalar`
equals rcl's for every scalar of test_inputs.RCL_TYPING, and a node refuses a file the CLI refuses, with
the same one-line reason, exit status 2, before rcl reads it.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import SCENARIOS
from test_inputs import RCL_TYPING

from tether_sim.cli.main import main
from tether_sim.config.scenario import rcl_scalar

pytestmark = pytest.mark.ros

PROBE = Path(__file__).with_name("ros_param_probe.py")
ROS_TYPE = {bool: "BOOL", int: "INTEGER", float: "DOUBLE", str: "STRING"}


def test_rcl_types_every_scalar_as_the_reader_does(tmp_path, ros_env):
    f = tmp_path / "typing.yaml"
    keys = "".join(f"    v{i}: {text}\n" for i, (text, _) in enumerate(RCL_TYPING))
    f.write_text("/**:\n  ros__parameters:\n" + keys)
    p = subprocess.run([sys.executable, str(PROBE), str(f)], capture_output=True, text=True, timeout=60, env=ros_env)
    assert p.returncode == 0, p.stderr
    got = json.loads(p.stdout.strip().splitlines()[-1])
    for i, (text, _) in enumerate(RCL_TYPING):
        mine = rcl_scalar(text)
        rcl_type, rcl_repr = got[f"v{i}"]
        assert rcl_type == ROS_TYPE[type(mine)], (text, rcl_type, mine)
        if isinstance(mine, float) and math.isnan(mine):
            assert rcl_repr == "nan"
        else:
            assert rcl_repr == repr(mine), (text, rcl_repr, mine)


def _node(ros_env, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "tether_sim.nodes.density_model", *args], capture_output=True,
                          text=True, timeout=60, env=ros_env)


@pytest.mark.parametrize("body", [
    "    altitude_km: 160\n",                       # an integer to rcl: the node's double parameter refuses it
    "    mass_kg: 20.0\n    mass_kg: 30.0\n",       # rcl: the last wins silently
    "    bogus_key: 1.0\n",                         # rcl: ignored (a warning at most)
    "    rho_day_kg_m3: &r 1.0e-9\n    rho_night_kg_m3: *r\n",  # rcl refuses aliases, with a traceback before
])
def test_a_node_refuses_what_the_cli_refuses_with_the_same_line(tmp_path, ros_env, capsys, body):
    f = tmp_path / "bad.yaml"
    f.write_text("/**:\n  ros__parameters:\n" + body)
    assert main(["simulate", "--scenario", str(f)]) == 2
    cli_reason = capsys.readouterr().err.strip().split(": error: ", 1)[1]
    p = _node(ros_env, "--ros-args", "--params-file", str(f))
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert lines[0] == f"density_model: invalid parameter: {cli_reason}"


def test_missing_file_and_trailing_p_are_one_line(tmp_path, ros_env):
    p = _node(ros_env, "--ros-args", "--params-file", str(tmp_path / "missing.yaml"))
    assert p.returncode == 2 and "cannot read scenario file" in p.stderr and "Traceback" not in p.stderr
    p = _node(ros_env, "--ros-args", "--params-file", str(SCENARIOS / "paper_fig4.yaml"), "-p")
    assert p.returncode == 2 and "Traceback" not in p.stderr, p.stderr
    ours = [ln for ln in p.stderr.splitlines() if ln.startswith("density_model:")]
    assert len(ours) == 1 and "trailing -p" in ours[0]  # (rcl logs its own [ERROR] line too)
