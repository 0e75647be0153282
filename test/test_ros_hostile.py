"""The permanent hostile tier over real DDS: raw serialized payloads on every topic a node subscribes to.

One bringup process holds every node that subscribes (simulator, density model, monitor, scene,
controller, recorder); a plain rclpy node publishes hypothesis-drawn raw payloads on each of their
input topics while the run goes on: random bytes, truncations of well-formed messages, and
well-formed messages with extreme values (negative or huge stamps, NaN, inf, 1e308, long strings,
JSON that is not a scenario).  The run completes, exits 0 without a traceback, the nodes say what
they ignored, and the bag it recorded opens.
"""

from __future__ import annotations

import json
import math

import pytest
from conftest import SCENARIOS, wait_for
from geometry_msgs.msg import PointStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.duration import Duration
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from rosutil import PlainNode, Tail
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from tether_sim import topics as T
from tether_sim.bag import BagReader
from tether_sim.nodes import qos

pytestmark = [pytest.mark.ros, pytest.mark.fuzz]

INPUTS = {T.JOINT_STATES: JointState, T.SCENARIO: String, T.DENSITY_REQUEST: PointStamped,
          T.DENSITY_STAMPED: PointStamped, T.REEL_RATE_CMD: JointState, T.CLOCK: Clock}
"""Every topic a node of the bringup subscribes to, with its type."""

_FLOAT = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, -0.0, 5e-324]) | st.floats()
_SEC = st.sampled_from([-(2**31), -1, 0, 2**31 - 1]) | st.integers(-(2**31), 2**31 - 1)
_NSEC = st.sampled_from([0, 999_999_999, 2**32 - 1]) | st.integers(0, 2**32 - 1)
_TEXT = st.text(max_size=40) | st.sampled_from(["/simulator#00000000:0", "", "x" * 5000])


def _stamped(msg, sec: int, nsec: int, frame: str):
    h = msg.header if hasattr(msg, "header") else None
    if h is not None:
        h.stamp.sec, h.stamp.nanosec, h.frame_id = sec, nsec, frame
    else:
        msg.clock.sec, msg.clock.nanosec = sec, nsec
    return msg


def _well_formed(topic: str) -> st.SearchStrategy[bytes]:
    cls = INPUTS[topic]
    if cls is String:
        docs = st.sampled_from([{"derived": {"omega_rad_s": -1}}, {"derived": {"omega_rad_s": 1e308}},
                                {"run_id": 5, "run": -1, "derived": {"omega_rad_s": 1.19e-3}},
                                {"run_id": "/simulator#ffffffff", "run": 2**70, "derived": {"omega_rad_s": 1e-3},
                                 "psi_start_rad": "x", "psi_end_rad": 1e308}, [1, 2], "null"])
        text = docs.map(json.dumps) | _TEXT
        return text.map(lambda s: bytes(serialize_message(String(data=s))))
    if cls is JointState:
        seq = st.lists(_FLOAT, max_size=4)
        names = st.lists(st.sampled_from(list(T.JOINT_NAMES) + ["", "x"]), max_size=4)

        def build(sec, nsec, frame, n, p, v, e):
            m = _stamped(JointState(name=n, position=p, velocity=v, effort=e), sec, nsec % 10**9, frame)
            return bytes(serialize_message(m))
        return st.builds(build, _SEC, _NSEC, _TEXT, names, seq, seq, seq)
    if cls is PointStamped:
        def build_p(sec, nsec, frame, x, y, z):
            m = _stamped(PointStamped(), sec, nsec % 10**9, frame)
            m.point.x, m.point.y, m.point.z = x, y, z
            return bytes(serialize_message(m))
        return st.builds(build_p, _SEC, _NSEC, _TEXT, _FLOAT, _FLOAT, _FLOAT)
    return st.builds(lambda sec, nsec: bytes(serialize_message(_stamped(Clock(), sec, nsec % 10**9, ""))),
                     _SEC, _NSEC)


def payloads(topic: str) -> st.SearchStrategy[bytes]:
    good = _well_formed(topic)
    truncated = st.tuples(good, st.integers(1, 64)).map(lambda g: g[0][:g[1]])
    # a nanosec of 1e9 or more, and a length field far beyond the payload: only raw bytes reach these
    raw_time = st.builds(lambda sec, ns: b"\x00\x01\x00\x00" + sec.to_bytes(4, "little", signed=True)
                         + ns.to_bytes(4, "little"), _SEC, st.integers(10**9, 2**32 - 1))
    huge_length = st.just(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a string or sequence of 2^31 - 1 elements
    return good | truncated | st.binary(min_size=1, max_size=96) | raw_time | huge_length


@settings(max_examples=max(40, settings.default.max_examples), deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def _publish_examples(data, pubs, node, counts, alive) -> None:
    if not alive():
        return
    topic = data.draw(st.sampled_from(sorted(pubs)))
    pubs[topic].publish(data.draw(payloads(topic)))
    counts[topic] = counts.get(topic, 0) + 1
    node.spin()


def test_raw_payloads_on_every_input_topic_kill_no_node(procs, domain_id, tmp_path):
    bag = tmp_path / "hostile"
    proc = procs.module("tether_sim.nodes.bringup", "--controller", "rupp", "--record", str(bag),
                        "--exit-when-done", "--ros-args", "--params-file", str(SCENARIOS / "paper_fig4.yaml"),
                        "-p", "orbits:=0.3", "-p", "realtime_factor:=300.0")
    log = Tail(proc)
    pub = PlainNode(domain_id, "hostile_payloads")
    counts: dict[str, int] = {}
    try:
        pubs = {t: pub.node.create_publisher(cls, t, qos.TOPICS[t][1]) for t, cls in INPUTS.items()}
        pub.wait(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 60,
                 "every input topic subscribed")
        _publish_examples(pubs=pubs, node=pub, counts=counts, alive=lambda: proc.poll() is None)
        wait_for(lambda: proc.poll() is not None, 120, "the run to end")
    finally:
        pub.close()
    log._thread.join(10)
    text = log.text()
    assert proc.returncode == 0, text[-4000:]
    assert "Traceback" not in text and "run 0 complete" in text, text[-4000:]
    assert sum(counts.values()) >= 40 and set(counts) == set(INPUTS), counts
    r = BagReader(bag).open()
    assert r.complete and r.topics[T.JOINT_STATES].message_count > 10


@pytest.mark.parametrize("alone", [False, True], ids=["bringup", "standalone"])
def test_a_raw_scenario_from_another_writer_leaves_the_monitor_its_simulators(domain_id, alone):
    """A payload of another writer that reaches the monitor's /tether/scenario reader before the executor first
    takes does not replace the simulator's latched sample: the reader keeps 16 (a keep-last 1 reader lost it)."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.publisher import Publisher
    from rosutil import PlainNode

    from tether_sim.nodes.bringup import build_parser, make_nodes
    from tether_sim.nodes.monitor import MonitorNode

    own, hostile = PlainNode(domain_id, "bringup_host"), PlainNode(domain_id, "hostile_scenario")
    flags = ["--no-scene", "--no-density"] + (["--no-monitor"] if alone else [])
    nodes = make_nodes(build_parser().parse_args(flags), context=own.ctx)
    if alone:  # its own node, as `ros2 run tether_sim monitor` beside the run: no hand-off
        nodes.append(MonitorNode(context=own.ctx, namespace="alone"))
    executor = SingleThreadedExecutor(context=own.ctx)
    try:
        monitor = next(n for n in nodes if isinstance(n, MonitorNode))
        pub: Publisher = hostile.node.create_publisher(String, T.SCENARIO, qos.STATIC_QOS)
        hostile.wait(lambda: pub.get_subscription_count() >= 1, 30, "the monitor's scenario reader")
        latched = next(p for p in nodes[0].publishers if p.topic_name == T.SCENARIO)
        assert latched.wait_for_all_acked(Duration(seconds=10)), "the simulator's scenario in the monitor's reader"
        pub.publish(b"\x00\x01\x00\x00\xff\xff\xff\x7f")  # a string of 2^31 - 1 characters: never deserialized
        assert pub.wait_for_all_acked(Duration(seconds=10)), "the payload acknowledged by every reader"
        for n in nodes:
            executor.add_node(n)
        wait_for(lambda: monitor.watch.omega is not None, 5, "the monitor's scenario",
                 poll=lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        executor.shutdown()
        for n in reversed(nodes):
            n.destroy_node()
        own.close()
        hostile.close()
