"""Monitor wiring in process (real rclpy node, messages handed to its callbacks): pairing by stamp on
/tether/joint_states, crossings equal to the library's, bad messages ignored."""

from __future__ import annotations

import json
import math

import pytest
import rclpy
from conftest import SCENARIOS
from rclpy.context import Context
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.nodes.monitor import MonitorNode, hermite_crossings
from tether_sim.nodes.stamps import sim_time_msg
from tether_sim.topics import JOINT_NAMES

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`


def test_hermite_crossing_of_a_cubic():
    # theta(x) = x^3 - x + pi/2 + 0.1 crosses pi/2 going down near x = 0.1 (a cubic: Hermite is exact)
    f = lambda x: x**3 - x + math.pi / 2 + 0.1  # noqa: E731
    df = lambda x: 3 * x**2 - 1  # noqa: E731
    (x, target, direction), = hermite_crossings(0.0, f(0.0), df(0.0), 0.5, f(0.5), df(0.5))
    assert target == pytest.approx(math.pi / 2) and direction == -1
    assert f(x) == pytest.approx(math.pi / 2, abs=1e-12)


@pytest.fixture
def monitor(domain_id):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain_id)
    node = MonitorNode(context=ctx)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def joint_state(t: float, theta: float, rate: float, names=JOINT_NAMES) -> JointState:
    js = JointState(name=list(names), position=[theta, 0.0, 1000.0], velocity=[rate, 0.0, 0.0],
                    effort=[0.0, 0.0, 1.0])
    js.header.stamp = sim_time_msg(t)
    return js


def test_pairing_by_stamp(monitor):
    """Samples before the scenario wait; duplicates are ignored; a stamp going back starts a new run."""
    sim = Simulation(load_scenario(str(SCENARIOS / "paper_fig4.yaml")))
    res = sim.run()
    om = sim.config.omega_rad_s
    msgs = [joint_state(t, th, r) for t, th, r in zip(res.time_s, res.theta, res.theta_rate)]
    for m in msgs[:30]:  # before the scenario: kept, not lost
        monitor._on_joint_state(m)
    monitor._on_scenario(String(data=json.dumps({"derived": {"omega_rad_s": om}})))
    for i, m in enumerate(msgs[30:], 30):
        monitor._on_joint_state(m)
        if i % 100 == 0:
            monitor._on_joint_state(m)  # a duplicate (e.g. a second recorder replaying): ignored
    got = [c[0] for c in monitor.crossings]
    assert len(got) == len(res.crossings)
    for g, lib in zip(got, res.crossings):
        assert abs(g - lib.orbit) < 1e-3  # Hermite between 2-degree samples vs the event-located crossing
    assert monitor.level == "ERROR"
    for m in msgs:  # the run again (a reset): the same crossings once more, from a fresh start
        monitor._on_joint_state(m)
    assert [c[0] for c in monitor.crossings] == got + got


@pytest.mark.parametrize("bad", [
    String(data="not json"), String(data='{"psi_start_rad": 0, "derived": {"omega_rad_s": 0}}'),
    String(data="[1, 2]"), String(data='{"derived": 5}'), String(data='{"derived": {"omega_rad_s": "inf"}}'),
])
def test_bad_scenario_is_ignored(monitor, bad):
    monitor._on_scenario(bad)
    assert monitor.watch.omega is None


def test_bad_samples_are_ignored_and_work_is_bounded(monitor):
    monitor._on_scenario(String(data=json.dumps({"derived": {"omega_rad_s": 1e-3}})))
    monitor._on_joint_state(joint_state(1.0, 0.1, 0.0))
    for js in (joint_state(2.0, math.nan, 0.0), joint_state(3.0, math.inf, 0.0), JointState(),
               joint_state(4.0, 0.1, 0.0, names=["x", "y", "z"])):
        monitor._on_joint_state(js)
    assert monitor.watch.crossings == 0
    monitor._on_joint_state(joint_state(5.0, 1e12, 0.0))  # across ~3e11 horizontals: counted, not enumerated
    assert monitor.watch.crossings > 1e11 and len(monitor.crossings) <= 8
    assert monitor.level == "ERROR"
