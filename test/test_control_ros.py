"""The controller node over real DDS (loopback, a domain per test): the loop closed through ROS equals the library.

With a test-side Stepper (the controller process alone) and with the real simulator (``bringup --controller``,
nodes' ``reel_rate_source: command`` lockstep): the theta history equals Simulation.run(controller=law) to
1e-9 rad; a controller that stops leaves the simulator stepping with 0 m/s (length held); bad samples and bad
commands are refused with a warning.
"""

from __future__ import annotations

import math
import signal

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from conftest import SCENARIOS, wait_for
from rosutil import Listener, PlainNode, Tail
from sensor_msgs.msg import JointState

from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.core.simulation import Simulation
from tether_sim.nodes import qos
from tether_sim.protocol.controller import ControllerSession

pytestmark = pytest.mark.ros  # DDS: deselected by `make test-fast`

FIG4 = str(SCENARIOS / "paper_fig4.yaml")
NAMES = ["in_plane_libration", "out_of_plane_libration", "tether_length"]


def stamp_of(t_s: float) -> Time:
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class FakeSimulator(PlainNode):
    """Publishes joint states and collects reel-rate commands keyed by stamp (ns)."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "test_sim")
        self.pub = self.node.create_publisher(JointState, qos.JOINT_STATES, qos.STATE_QOS)
        self.cmds: dict[int, float] = {}
        self.node.create_subscription(JointState, qos.REEL_RATE_CMD, self._on_cmd, qos.STATE_QOS)

    def _on_cmd(self, msg: JointState) -> None:
        assert list(msg.name) == ["tether_length"]
        self.cmds[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg.velocity[0]

    def send(self, t_s: float, theta: float, rate: float, length: float, lrate: float) -> int:
        msg = JointState()
        msg.header.stamp = stamp_of(t_s)
        msg.name = NAMES
        msg.position = [theta, 0.0, length]
        msg.velocity = [rate, 0.0, lrate]
        msg.effort = [0.0, 0.0, 0.0]
        self.pub.publish(msg)
        return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


@pytest.fixture
def fake_sim(domain_id):
    s = FakeSimulator(domain_id)
    yield s
    s.close()


def start_controller(procs, law: str = "robust", *extra: str):
    p = procs.module("tether_sim.nodes.controller", "--ros-args", "--params-file", FIG4, "-p", f"controller:={law}",
                     "-p", "orbits:=2.0", *extra)
    tail = Tail(p)
    tail.wait("answering", 60)
    return p, tail


def test_controller_node_over_dds_equals_the_library_and_refuses_bad_samples(procs, fake_sim):
    """The controller process answers the test's library Stepper over DDS: the loop equals the library's run
    (first 0.5 orbit) to 1e-9 rad; then samples with NaN, inf or a negative length get no command, a warning."""
    _, tail = start_controller(procs)
    params = load_scenario(FIG4, {"orbits": 2.0, "controller": "robust"})
    sim = Simulation(params)
    lib = sim.run(controller=make_controller("robust", params))
    wait_for(lambda: fake_sim.pub.get_subscription_count() > 0, 30, "the controller's subscription",
             poll=fake_sim.spin)
    st = sim.stepper()
    thetas, lengths = [st.theta], [st.length_m]
    while st.psi < sim.psi_start + math.pi:
        s = st.state
        key = fake_sim.send(s.time_s, s.theta_rad, s.theta_rate_rad_s, s.length_m, s.length_rate_m_s)
        fake_sim.wait(lambda key=key: key in fake_sim.cmds, 30, f"the command for stamp {key}")
        a, b = st.peek()
        st.advance(sim.model.step_density(a, b), fake_sim.cmds[key])
        thetas.append(st.theta)
        lengths.append(st.length_m)
    n = len(thetas)
    assert n > 80
    assert np.max(np.abs(np.array(thetas) - lib.theta[:n])) < 1e-9
    assert np.max(np.abs(np.array(lengths) - lib.length_m[:n])) < 1e-6
    assert max(abs(u) for u in fake_sim.cmds.values()) <= 0.2 + 1e-12
    t = st.time_s + 100.0
    bad = [fake_sim.send(t, math.nan, 0.0, 1000.0, 0.0), fake_sim.send(t + 1, 0.5, math.inf, 1000.0, 0.0),
           fake_sim.send(t + 2, 0.5, 0.0, -5.0, 0.0)]
    good = fake_sim.send(t + 3, 1.0, 1e-4, 1000.0, 0.0)
    fake_sim.wait(lambda: good in fake_sim.cmds, 30, "the answer to the good sample")
    tail.wait("ignored", 10)
    assert not any(k in fake_sim.cmds for k in bad)
    assert abs(fake_sim.cmds[good]) <= 0.2 + 1e-12
    assert "Traceback" not in tail.text()


def test_controller_needs_a_law():
    """controller: none is refused with a one-line reason (the node exits 2 with it, as every node)."""
    from tether_sim.errors import ParameterError

    with pytest.raises(ParameterError, match="controller: the controller node needs a law"):
        ControllerSession(load_scenario(FIG4, {"controller": "none"}))


def test_session_repeats_resets_and_bad_samples():
    params = load_scenario(FIG4, {"orbits": 2.0, "controller": "robust"})
    ses = ControllerSession(params)
    a = ses.answer(0, NAMES, [1.0, 0.0, 1000.0], [0.0, 0.0, 0.0])
    assert a.command_m_s is not None and not a.repeated
    again = ses.answer(0, NAMES, [1.0, 0.0, 1000.0], [0.0, 0.0, 0.0])
    assert again.repeated and again.command_m_s == a.command_m_s and ses.answered == 1
    ses.answer(10_000_000_000, NAMES, [1.0, 0.0, 1001.0], [1e-4, 0.0, 0.2])
    back = ses.answer(0, NAMES, [1.0, 0.0, 1000.0], [0.0, 0.0, 0.0])
    assert back.reset and back.command_m_s == a.command_m_s  # the law started over: the same first answer
    for names, pos, vel in ((["tether_length"], [1000.0], [0.0]), (NAMES, [math.nan, 0, 1000.0], [0, 0, 0]),
                            (NAMES, [1.0, 0, 0.0], [0, 0, 0]), (NAMES, [1.0, 0], [0, 0])):
        ans = ses.answer(20_000_000_000, names, pos, vel)
        assert ans.command_m_s is None and "ignored" in ans.problem


# --- with the real simulator (nodes' reel_rate_source: command lockstep) --------------------------------------
class StateListener(Listener):
    """The Listener plus every /tether/joint_states sample (theta, l, dl/dt) and every reel-rate command seen."""

    def __init__(self, domain_id: int):
        super().__init__(domain_id)
        self.samples: list[tuple[int, float, float, float]] = []
        self.node.create_subscription(JointState, qos.JOINT_STATES, self._on_state, qos.STATE_QOS)

    def _on_state(self, msg: JointState) -> None:
        self.samples.append((msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, msg.position[0],
                             msg.position[2], msg.velocity[2]))


@pytest.fixture
def states(domain_id):
    lst = StateListener(domain_id)
    yield lst
    lst.close()


RUN = ["--ros-args", "--params-file", FIG4, "-p", "realtime_factor:=0.0", "-p", "autostart:=false",
       "-p", "orbits:=2.0"]


def _library(orbits: float = 2.0, **overrides):
    params = load_scenario(FIG4, {"orbits": orbits, "controller": "robust", **overrides})
    sim = Simulation(params)
    law = make_controller("robust", params)
    return sim.run(controller=law), law


# paper_fig4 (day/night step 7 %: the (H3) preview alone), and the band's corner, where the law solves its
# periodic schedule (P1) at the first night (~1 s inside the controller's callback; command_timeout_s 10 s)
CASES = {"paper_fig4": {}, "corner_schedule": {"rho_day_kg_m3": 0.8e-9, "rho_night_kg_m3": 1.25e-9}}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bringup_with_the_controller_equals_the_library(procs, states, case):
    """bringup --controller robust: simulator, density model and controller close the loop over DDS."""
    lib, law = _library(**CASES[case])
    assert (law.schedule is not None) == (case == "corner_schedule")
    extra = [a for k, v in CASES[case].items() for a in ("-p", f"{k}:={v:.6e}")]  # a YAML float (with a dot)
    log = Tail(procs.module("tether_sim.nodes.bringup", "--controller", "robust", "--no-scene", "--no-monitor",
                            "--exit-when-done", *RUN, *extra))
    states.wait_connected(monitor=False)
    assert states.call("/simulator/resume").success
    n = lib.theta.size  # the initial sample and every step end
    states.wait(lambda: len(states.samples) >= n, 120, f"{n} joint_states samples")
    states.hold(0.3)
    theta = np.array([s[1] for s in states.samples])
    length = np.array([s[2] for s in states.samples])
    assert theta.size == n
    assert np.max(np.abs(theta - lib.theta)) < 1e-9
    assert np.max(np.abs(length - lib.length_m)) < 1e-6
    assert np.max(np.abs([s[3] for s in states.samples])) <= 0.2 + 1e-12
    assert "no reel-rate command" not in log.text() and "Traceback" not in log.text()
    assert ("periodic schedule solved in" in log.text()) == (case == "corner_schedule")  # the node says so


def test_simulator_holds_the_length_when_the_controller_stops(procs, states):
    """Controller killed mid-run: the simulator warns and steps with the safe rate 0 m/s (length held)."""
    ctl = procs.module("tether_sim.nodes.controller", *RUN, "-p", "controller:=robust")
    ctl_log = Tail(ctl)
    ctl_log.wait("answering", 60)  # up before the simulator's first sample goes out
    sim = Tail(procs.module("tether_sim.nodes.simulator", *RUN, "-p", "reel_rate_source:=command", "-p",
                            "command_timeout_s:=0.5", "-p", "density_source:=internal"))
    states.wait_connected(monitor=False)
    assert states.call("/simulator/resume").success
    states.wait(lambda: len(states.samples) >= 60, 60, "60 closed-loop samples")
    ctl.send_signal(signal.SIGINT)
    ctl.wait(timeout=20)
    k = len(states.samples)
    sim.wait("no reel-rate command", 30)
    states.wait(lambda: len(states.samples) >= k + 5, 30, "steps after the controller stopped")
    states.hold(0.5)
    rates = [s[3] for s in states.samples]
    # the controller reeled until it stopped (samples may still have been in flight when it was killed);
    # from then on every step holds the length: rate exactly 0 and one length
    last = max(i for i, r in enumerate(rates) if r != 0.0)
    assert last >= 30, "the controller was reeling before it stopped"
    after = states.samples[last + 1:]
    assert len(after) >= 4 and len(states.samples) >= k + 5
    assert len({s[2] for s in after}) == 1, "steps after the loss hold the length (0 m/s)"
    assert all(math.isfinite(s[1]) for s in states.samples)


def test_simulator_refuses_bad_commands_with_a_warning(procs, states):
    """NaN, inf and beyond controller_max_reel_rate_m_s: refused with the reason; the step never uses them."""
    sim = Tail(procs.module("tether_sim.nodes.simulator", *RUN, "-p", "reel_rate_source:=command", "-p",
                            "command_timeout_s:=6.0", "-p", "density_source:=internal"))
    pub = states.node.create_publisher(JointState, qos.REEL_RATE_CMD, qos.STATE_QOS)
    states.wait_connected(monitor=False)
    states.wait(lambda: pub.get_subscription_count() > 0, 30, "the simulator's command subscription")
    assert states.call("/simulator/resume").success
    states.wait(lambda: len(states.samples) >= 1, 30, "the initial sample")
    stamp = states.samples[0][0]
    for bad, reason in ((math.nan, "not finite"), (-0.21, "beyond the limit +-0.2 m/s")):
        msg = JointState()
        msg.header.stamp = Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        msg.name = ["tether_length"]
        msg.velocity = [bad]
        pub.publish(msg)
        sim.wait(reason, 10)  # one warning each (the simulator throttles them to one per 2 s)
        states.hold(2.1)
    states.wait(lambda: len(states.samples) >= 2, 30, "the step after the timeout")
    assert states.samples[1][3] == 0.0 and states.samples[1][2] == states.samples[0][2]  # the safe rate
    assert "Traceback" not in sim.text()


@pytest.mark.parametrize("law", ["robust", pytest.param("adaptive", marks=pytest.mark.slow)])
def test_bringup_realistic_sensing_equals_the_library_for_a_seed(procs, states, law):
    """bringup --controller LAW --sensing realistic (sensor and EKF in the controller node, the lagging
    reel in the simulator): the same seed gives the library's closed loop to 1e-9 rad (adaptive: the law
    takes the EKF's density)."""
    real = str(SCENARIOS / "realistic.yaml")
    params = load_scenario(real, {"orbits": 0.3, "seed": 11})
    sim = Simulation(params)
    lib = sim.run(controller=make_controller(law, sim.params))
    log = Tail(procs.module("tether_sim.nodes.bringup", "--controller", law, "--sensing", "realistic",
                            "--no-scene", "--no-monitor", "--exit-when-done", "--ros-args", "--params-file", real,
                            "-p", "realtime_factor:=0.0", "-p", "autostart:=false", "-p", "orbits:=0.3",
                            "-p", "seed:=11"))
    states.wait_connected(monitor=False)
    assert states.call("/simulator/resume").success
    n = lib.theta.size
    states.wait(lambda: len(states.samples) >= n, 120, f"{n} joint_states samples")
    states.hold(0.3)
    theta = np.array([s[1] for s in states.samples])
    assert theta.size == n
    assert np.max(np.abs(theta - lib.theta)) < 1e-9
    assert np.max(np.abs(np.array([s[2] for s in states.samples]) - lib.length_m)) < 1e-6
    assert "Traceback" not in log.text()
