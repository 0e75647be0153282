"""The committed Foxglove layout (foxglove/tether_sim_layout.json): every panel is placed, and every topic and
message path it plots exists in the tether_sim topic table with that field in the ROS message type."""

from __future__ import annotations

import json
import re

import pytest
from conftest import REPO

from tether_sim import topics
from tether_sim.core.simulation import Simulation

LAYOUT = REPO / "foxglove" / "tether_sim_layout.json"
SCRIPT_PREFIX = "/studio_script/"


@pytest.fixture(scope="module")
def layout() -> dict:
    return json.loads(LAYOUT.read_text(encoding="utf-8"))


def _leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    return _leaves(node["first"]) + _leaves(node["second"])


def _script(layout: dict) -> tuple[list[str], str, set[str], str]:
    (node,) = layout["userNodes"].values()
    src = node["sourceCode"]
    inputs = json.loads(re.search(r"export const inputs = (\[[^\]]*\]);", src).group(1))
    output = re.search(r'export const output = "([^"]+)";', src).group(1)
    fields = set(re.findall(r"^\s+(\w+): number;", re.search(r"type Output = \{([^}]*)\}", src, re.S).group(1), re.M))
    return inputs, output, fields, src


def _field_exists(type_name: str, path: str) -> bool:
    """``path`` (e.g. ``point.x``, ``position[0]``, ``data``) is a field chain of ROS type ``type_name``."""
    from tether_sim.bag import get_message_class

    cls = get_message_class(type_name)
    for part in path.split("."):
        m = re.fullmatch(r"(\w+)(\[\d+\])?", part)
        if not m:
            return False
        fields = cls.get_fields_and_field_types()
        t = fields.get(m.group(1))
        if t is None:
            return False
        if m.group(2) and not (t.startswith("sequence<") or t.endswith("]")):
            return False  # an index on a scalar
        inner = re.sub(r"^sequence<(.+?)(, \d+)?>$|\[\d*\]$", r"\1", t)
        if "/" in inner:
            pkg, name = inner.split("/")
            cls = get_message_class(f"{pkg}/msg/{name}")
        else:
            cls = None
    return True


def test_layout_panels_are_all_placed(layout):
    placed = _leaves(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"])
    kinds = {pid.split("!")[0] for pid in placed}
    assert {"3D", "Plot", "StateTransitions", "RawMessages", "DiagnosticSummary"} <= kinds


def test_layout_paths_exist(layout):
    """Every plotted path names a tether_sim topic and an existing field (or the user script's output)."""
    inputs, output, out_fields, _ = _script(layout)
    types = topics.types()
    paths = []
    for pid, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            paths.append(p["value"])
        if "topicPath" in cfg:
            assert cfg["topicPath"] in types, pid
        if "topicToRender" in cfg:
            assert cfg["topicToRender"] in types, pid
        for topic in cfg.get("topics", {}):
            assert topic in types, (pid, topic)
    assert paths
    for path in paths:
        if path.startswith(SCRIPT_PREFIX):
            topic, _, field = path.rpartition(".")
            assert topic == output and field in out_fields, path
            continue
        topic = next((t for t in sorted(types, key=len, reverse=True) if path.startswith(t + ".")), None)
        assert topic is not None, f"{path}: not a tether_sim topic"
        assert _field_exists(types[topic], path[len(topic) + 1:]), path
    assert layout["configById"]["3D!tether_scene"]["followTf"] == "orbit_frame"
    assert "/tether/scene" in layout["configById"]["3D!tether_scene"]["topics"]


def test_layout_script_reads_what_the_simulator_publishes(layout):
    """The theta plot's user script: inputs are tether_sim topics; the scenario keys it reads are the simulator's
    (Simulation.summary(), published as "derived" in /tether/scenario); it finds theta by the joint name."""
    inputs, output, fields, src = _script(layout)
    assert set(inputs) <= set(topics.types()) and output.startswith(SCRIPT_PREFIX)
    assert {"theta_deg", "theta_01_deg", "theta_02_deg", "horizontal_deg"} == fields
    summary = Simulation.from_scenario("paper_fig4").summary()
    for key in re.findall(r"derived\.(\w+)", src):
        assert key in summary, key
    assert f'"{topics.JOINT_NAMES[0]}"' in src


def test_setup_installs_the_layout():
    text = (REPO / "setup.py").read_text()
    assert 'f"share/{PACKAGE}/foxglove", glob("foxglove/*.json")' in text
