"""The committed reference bag (bags/reference/paper_fig4, ``make reference-bag``) against the code of today.

A fresh library run of the same scenario and the code's own tables decide what the bag must hold, so the test
fails as soon as the two drift (then regenerate with ``make reference-bag``):

* the recorded topics and types are exactly the topics of :data:`tether_sim.topics.TOPICS` that the bringup
  (simulator, density model, monitor, scene; no controller) publishes;
* every topic the step schedule drives has exactly the library's count (one sample per step, one more
  JointState for the initial state; one crossing message per library crossing); topics driven by wall time
  (/diagnostics, /tether/scene, retried density requests) only need to be there;
* the recorded scenario carries the parameters of the scenario file, and the recorded 3D scene has the
  markers (namespaces and ids) that :func:`tether_sim.nodes.scene.build_markers` draws today.

The bag is read with ``rosbags`` (an independent reader).
"""

from __future__ import annotations

import json
import math
from collections import Counter
from pathlib import Path

import pytest
from conftest import REPO, SCENARIOS

from tether_sim import topics
from tether_sim.config.scenario import load_scenario
from tether_sim.config.schema import json_safe
from tether_sim.core.simulation import Simulation
from tether_sim.nodes.params import GROUPS, schema_params
from tether_sim.nodes.simulator import DECLARED_NAMES

BAG = REPO / "bags" / "reference" / "paper_fig4"
SCENARIO = SCENARIOS / "paper_fig4.yaml"
OVERRIDES = {"realtime_factor": 0.0}  # as `make reference-bag` runs it
WALL_TIME_DRIVEN = {topics.DIAGNOSTICS, topics.SCENE, topics.DENSITY_REQUEST, topics.DENSITY_STAMPED}
"""Counts that depend on wall time or retries (diagnostics once a second, scenes when samples pause, a request
sent again after a timeout and its answer), not on the run."""
NOT_IN_BRINGUP = {"controller", topics.BEADS_PUBLISHER}
"""Publishers of TOPICS that a plain bringup (no --controller, a rigid tether) does not run."""


def _read(bag: Path) -> tuple[dict[str, str], Counter[str], dict[str, list[bytes]]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts: Counter[str] = Counter({c.topic: 0 for c in reader.connections})
        keep = {topics.SCENARIO: [], topics.SCENE: [], topics.JOINT_STATES: []}  # type: dict[str, list[bytes]]
        for conn, _t, raw in reader.messages():
            counts[conn.topic] += 1
            if conn.topic in keep:
                keep[conn.topic].append(raw)
    return types, counts, keep


@pytest.fixture(scope="module")
def bag():
    if not (BAG / "metadata.yaml").is_file():
        pytest.fail(f"{BAG} is missing: make reference-bag")
    return _read(BAG)


@pytest.fixture(scope="module")
def library():
    sim = Simulation(load_scenario(str(SCENARIO), OVERRIDES))
    return sim, sim.run()


def test_topics_and_types_are_the_bringups(bag):
    types, _counts, _keep = bag
    want = {t.name: t.type for t in topics.TOPICS if t.publisher not in NOT_IN_BRINGUP}
    assert types == want


def test_counts_of_the_schedule_driven_topics_equal_the_library_run(bag, library):
    _types, counts, _keep = bag
    sim, res = library
    steps = len(res.psi) - 1  # index 0: the initial state
    want = {t.name: steps for t in topics.TOPICS if t.qos == "state" and t.publisher not in NOT_IN_BRINGUP}
    want[topics.JOINT_STATES] = steps + 1
    want[topics.SCENARIO] = 1
    want[topics.CROSSING] = len(res.crossings)
    want[topics.SLACK] = len(res.slack_events)
    want[topics.OUT_OF_PLANE] = 0 if res.phi is None else int(
        math.degrees(float(max(abs(res.phi)))) > sim.params["out_of_plane_warn_deg"])
    for topic in WALL_TIME_DRIVEN:
        assert counts[topic] >= 1, topic
        want.pop(topic, None)
    assert {t: counts[t] for t in want} == want
    for topic in (topics.DENSITY_REQUEST, topics.DENSITY_STAMPED):
        assert counts[topic] >= steps, topic  # one per step at least (retries add more)


def test_recorded_scenario_and_scene_are_what_the_code_makes_today(bag):
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    from tether_sim.nodes.scene import build_markers, joint_values
    from tether_sim.protocol.scene import parse_scenario, scene_state

    _types, _counts, keep = bag
    (raw_scenario,) = keep[topics.SCENARIO]
    text = deserialize_message(raw_scenario, String).data
    recorded = json.loads(text)["parameters"]
    declared = [p.name for p in schema_params(GROUPS, DECLARED_NAMES)]  # what the simulator declares today
    values = json_safe(load_scenario(str(SCENARIO), OVERRIDES))
    assert recorded == {name: values[name] for name in declared}
    scenario = parse_scenario(text)
    last = deserialize_message(keep[topics.SCENE][-1], MarkerArray)
    js = deserialize_message(keep[topics.JOINT_STATES][-1], JointState)
    theta, phi, length = joint_values(js, scenario.tether_length_m)
    today = build_markers(scene_state(scenario, js.header.stamp.sec + js.header.stamp.nanosec * 1e-9, theta, phi,
                                      length), js.header.stamp, scenario)
    assert sorted((m.ns, m.id) for m in last.markers) == sorted((m.ns, m.id) for m in today.markers)
