"""Monitor pairing and crossing interpolation, in process (real rclpy node, no traffic needed)."""

from __future__ import annotations

import json
import math
import random

import pytest
import rclpy
from rclpy.context import Context
from std_msgs.msg import Float64, String

from conftest import SCENARIOS
from tether_sim.nodes.monitor import MonitorNode, hermite_crossings
from tether_sim.schema import load_scenario
from tether_sim.simulation import Simulation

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


def test_pairing_by_sequence_number(monitor):
    """Parts of the samples in a shuffled order (and a stream joined late) are never mis-paired."""
    sim = Simulation(load_scenario(str(SCENARIOS / "paper_fig4.yaml")))
    res = sim.run()
    om = sim.config.omega_rad_s
    scenario = {"psi_start_rad": sim.psi_start, "derived": {"omega_rad_s": om}}
    streams: dict[int, list[tuple[int, float]]] = {0: [], 1: [], 2: []}
    for i in range(1, res.psi.size):
        streams[0].append((i, res.theta[i]))
        streams[1].append((i, res.theta_prime[i] * om))
        if i > 3:  # the Psi stream joined three samples late: samples 1..3 never complete
            streams[2].append((i, res.psi[i]))
    rng = random.Random(4)
    parts = []  # a random interleaving of the three topics; each topic stays in order, as DDS delivers it
    while any(streams.values()):
        which = rng.choice([w for w, s in streams.items() if s])
        i, value = streams[which].pop(0)
        parts.append((i, which, value))
    for i, which, value in parts[:30]:  # samples before the scenario arrives are kept, not lost
        monitor._part(which, Float64(data=float(value)), {"publication_sequence_number": i})
    monitor._on_scenario(String(data=json.dumps(scenario)))
    for i, which, value in parts[30:]:
        monitor._part(which, Float64(data=float(value)), {"publication_sequence_number": i})
    got = [c[0] for c in monitor.crossings]
    assert len(got) == len(res.crossings)
    for g, lib in zip(got, res.crossings):
        assert abs(g - lib.orbit) < 1e-3
    assert monitor.level == "ERROR"
