"""Samples that do not belong to the run (tether_sim.protocol.run): the monitor's watch and the controller's session
ignore them, a latched ERROR stays latched, no crossing is invented or lost; then the same over real DDS with a
hostile publisher beside a real bringup.
"""

from __future__ import annotations

import math
import random
import re
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tether_sim.config.scenario import load_scenario
from tether_sim.core.simulation import Simulation
from tether_sim.protocol.monitor import ERROR, EventKind, Watch
from tether_sim.protocol.run import FOREIGN, NEW, SAME, RunFilter, run_frame_id

RUN = "/simulator#0123abcd"
OWN = run_frame_id(RUN, 0)


def _fig4():
    sim = Simulation.from_scenario("paper_fig4")
    res = sim.run()
    om = sim.config.omega_rad_s
    doc = {"run_id": RUN, "run": 0, "derived": {"omega_rad_s": om}, "psi_start_rad": sim.psi_start,
           "psi_end_rad": sim.psi_end}
    samples = [(int(round(t * 1e9)), th, r) for t, th, r in zip(res.time_s, res.theta, res.theta_rate)]
    # the stretch of the run with its first two crossings (orbits 8.58 and 9.46; samples 1553 and 1713)
    part = samples[1500:1760]
    assert sum(1 for c in res.crossings if part[0][0] < c.time_s * 1e9 < part[-1][0]) == 2
    return doc, part, 2


DOC, SAMPLES, CROSSINGS = _fig4()


def _watch() -> Watch:
    w = Watch(math.radians(75.0), math.radians(30.0))
    assert w.on_scenario(DOC)[1] is None
    return w


def test_run_filter_rules():
    f = RunFilter(silence_s=5.0)
    assert f.classify(OWN, 0.0) == (NEW, None)
    f.follow(OWN, 0.0)
    assert f.classify(OWN, 1.0)[0] == SAME
    assert f.classify(run_frame_id(RUN, 1), 1.0)[0] == NEW  # a reset
    assert f.classify("", 1.0)[0] == FOREIGN and f.classify("/simulator#ffffffff:0", 1.0)[0] == FOREIGN
    legacy = RunFilter()
    legacy.follow("", 0.0)
    assert legacy.classify("", 0.0)[0] == SAME and legacy.classify(OWN, 0.0)[0] == NEW  # a run id takes over
    legacy.expected = "/simulator#ffffffff"
    assert legacy.classify(OWN, 0.0)[0] == FOREIGN  # not the scenario's simulator
    assert f.classify("/simulator#ffffffff:0", 6.0)[0] == NEW  # the followed run went silent
    f.follow(run_frame_id(RUN, 2), 7.0)
    assert f.classify(run_frame_id(RUN, 1), 7.0)[0] == FOREIGN  # an earlier run of the same simulator
    pinned = RunFilter()
    pinned.pin(RUN)
    assert pinned.classify("/simulator#ffffffff:0", 100.0)[0] == FOREIGN
    assert pinned.classify(run_frame_id(RUN, 3), 100.0)[0] == NEW


def test_a_future_stamped_foreign_sample_keeps_the_latched_error():
    """One foreign sample stamped 2^31 - 1 s after the run's crossing: ERROR stays, no crossing at orbit 407,842."""
    w = _watch()
    for stamp, th, r in SAMPLES:
        w.on_sample(stamp, th, r, run=OWN)
    assert w.level == ERROR and w.crossings == CROSSINGS
    for frame in ("", OWN, "/simulator#ffffffff:0"):
        evs, why = w.on_sample((2**31 - 1) * 10**9, 0.1, 0.0, run=frame)
        assert evs == [] and why
    evs, why = w.on_sample(SAMPLES[5][0], 0.1, 0.0, run=OWN)  # back in time, same run, no new scenario
    assert evs == [] and "before the run's last one" in why
    assert w.level == ERROR and w.crossings == CROSSINGS and w.ignored == 4


@settings(max_examples=max(10, settings.default.max_examples // 5), deadline=None)
@given(seed=st.integers(0, 2**32 - 1), every=st.integers(1, 5),
       frame=st.sampled_from(["", "/simulator#ffffffff:0", run_frame_id(RUN, 0)[:-1] + "x", "x:y:1"]),
       stamp=st.sampled_from(["copy", "random", "huge", "back"]))
def test_interleaved_foreign_samples_neither_invent_nor_hide_a_crossing(seed, every, frame, stamp):
    """Foreign samples between the run's own, with any stamps: exactly the run's crossings, at the run's times."""
    rng = random.Random(seed)
    clean, w = _watch(), _watch()
    for stamp_ns, th, r in SAMPLES:
        clean.on_sample(stamp_ns, th, r, run=OWN)
    last = SAMPLES[-1][0]
    for i, (stamp_ns, th, r) in enumerate(SAMPLES):
        if i % every == 0:
            fs = {"copy": stamp_ns + 1, "random": rng.randrange(0, last), "huge": (2**31 - 1) * 10**9,
                  "back": max(0, stamp_ns - 10**9)}[stamp]
            assert w.on_sample(fs, rng.uniform(-4, 4), rng.uniform(-1, 1), run=frame)[0] == []
        w.on_sample(stamp_ns, th, r, run=OWN)
    assert [(e.kind, e.time_s) for e in w.events] == [(e.kind, e.time_s) for e in clean.events]
    assert w.crossings == clean.crossings == CROSSINGS and w.level == ERROR


def test_a_reset_and_a_replayed_pass_start_afresh_but_reversed_stamps_do_not():
    w = _watch()
    for stamp, th, r in SAMPLES:
        w.on_sample(stamp, th, r, run=OWN)
    for stamp, th, r in SAMPLES:  # a reset: the next run number, the same crossings once more
        w.on_sample(stamp, th, r, run=run_frame_id(RUN, 1))
    assert sum(e.kind is EventKind.CROSSING for e in w.events) == 2 * CROSSINGS
    w.on_scenario({**DOC, "run": 1})  # a replay from the start announces itself with the scenario
    for stamp, th, r in SAMPLES:
        w.on_sample(stamp, th, r, run=run_frame_id(RUN, 1))
    assert sum(e.kind is EventKind.CROSSING for e in w.events) == 3 * CROSSINGS
    rev = _watch()
    reasons = [rev.on_sample(stamp, th, r, run=OWN)[1] for stamp, th, r in reversed(SAMPLES)]
    assert rev.crossings == 0 and all("before the run's last one" in x for x in reasons[1:])


def test_the_controller_answers_only_its_run():
    from tether_sim.protocol.controller import LENGTH, THETA, ControllerSession

    params = load_scenario("paper_fig4", {"controller": "rupp"})
    clean, hostile = ControllerSession(params), ControllerSession(params)
    hostile.runs.expected = RUN  # the scenario's run_id (the node takes it from /tether/scenario)
    names = [THETA, LENGTH]
    out_clean, out_hostile = [], []
    for stamp, th, r in SAMPLES[:200]:
        out_clean.append(clean.answer(stamp, names, [th, 1000.0], [r, 0.0], run=OWN).command_m_s)
        for frame, fs in (("", (2**31 - 1) * 10**9), ("/simulator#ffffffff:0", stamp + 7)):
            ans = hostile.answer(fs, names, [-th, 900.0], [r, 0.0], run=frame)
            assert ans.command_m_s is None and ans.problem
        out_hostile.append(hostile.answer(stamp, names, [th, 1000.0], [r, 0.0], run=OWN).command_m_s)
        ans = hostile.answer(stamp // 2, names, [-th, 900.0], [r, 0.0], run=OWN)  # the run's id, a stamp back
        assert ans.command_m_s is None and "before the run's last one" in ans.problem
    assert out_hostile == out_clean


@pytest.mark.ros
@pytest.mark.slow
def test_a_hostile_publisher_beside_bringup_changes_nothing(procs, domain_id):
    """Foreign JointStates (no run id, future stamps, the run's own frame_id with stamps going back) beside a real
    bringup: its monitor reports exactly the library's crossings, and the bringup warns about the other
    publisher."""
    from conftest import SCENARIOS, wait_for
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosutil import Listener, Tail
    from sensor_msgs.msg import JointState

    from tether_sim import topics as T
    from tether_sim.nodes.stamps import sim_time_msg

    fig4 = str(SCENARIOS / "paper_fig4.yaml")
    lst = Listener(domain_id)
    try:
        pub = lst.node.create_publisher(JointState, T.JOINT_STATES,
                                        QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        proc = procs.module("tether_sim.nodes.bringup", "--exit-when-done", "--no-scene", "--ros-args",
                            "--params-file", fig4, "-p", "realtime_factor:=0.0", "-p", "orbits:=9.6")
        log = Tail(proc)
        rng = random.Random(7)
        k = 0
        next_at = time.monotonic()
        while proc.poll() is None:
            # paced at 200 samples/s, a second run's pace
            while time.monotonic() < next_at:
                lst.spin()
            next_at += 0.005
            m = JointState(name=list(T.JOINT_NAMES), position=[rng.uniform(-4, 4), 0.0, 1000.0],
                           velocity=[rng.uniform(-1, 1), 0.0, 0.0], effort=[0.0, 0.0, 1.0])
            m.header.stamp = sim_time_msg([2**31 - 1, rng.uniform(0, 5e4), 1.0][k % 3])
            m.header.frame_id = ["", "/simulator#ffffffff:0", "x"][k % 3]
            pub.publish(m)
            k += 1
        wait_for(lambda: proc.poll() is not None, 120, "the bringup to end")
        log._thread.join(10)
        text = log.text()
        assert proc.returncode == 0, text[-3000:]
        got = [float(x) for x in re.findall(r"tether crossed the local horizontal .*? at orbit ([0-9.]+)", text)]
        assert len(got) == 2 and abs(got[0] - 8.5806) < 1e-3, text[-6000:]  # the library's: orbits 8.58, 9.46
        assert "another run publishes on this domain: /tether/joint_states (+1)" in text
        assert k > 100  # (dropped by DDS before the monitor's queue: a content filter on the run id)
    finally:
        lst.close()


@pytest.mark.ros
@pytest.mark.parametrize("node", ["monitor", pytest.param("controller", marks=pytest.mark.slow)])  # 20 s: its law
def test_a_standalone_consumer_filters_foreign_runs_in_dds(procs, domain_id, node):
    """A monitor (or controller) started alone follows the run the scenario names with its DDS content filter
    open; the first foreign sample narrows the filter to the run (in the run's stream, by a handover): 20 foreign
    samples (other run ids, none, future stamps) after each of the run's own never reach its callback (only the
    first is warned about), and the monitor flags exactly the run's 2 crossings (no sample lost in the change)."""
    import contextlib
    import json

    from conftest import SCENARIOS
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosutil import Listener, Tail
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from tether_sim import topics as T
    from tether_sim.nodes import qos

    args = ["--ros-args", "--params-file", str(SCENARIOS / "paper_fig4.yaml")]
    log = Tail(procs.module(f"tether_sim.nodes.{node}", *args, *(["-p", "controller:=rupp"] if node == "controller"
                                                                 else [])))
    lst = Listener(domain_id)
    try:
        pub = lst.node.create_publisher(JointState, T.JOINT_STATES,
                                        QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
        scn = lst.node.create_publisher(String, T.SCENARIO, qos.STATIC_QOS)
        lst.wait(lambda: pub.get_subscription_count() > 0 and scn.get_subscription_count() > 0, 60, f"the {node}")
        scn.publish(String(data=json.dumps(DOC)))
        filtered = f"DDS passes only the samples of run {RUN!r}"

        def only_the_run() -> bool:  # the node says when DDS filters on the run (and not on samples without id)
            return any(line.endswith(filtered) for line in log.text().splitlines())


        def sample(stamp_ns: int, theta: float, rate: float, frame: str) -> JointState:
            m = JointState(name=list(T.JOINT_NAMES), position=[theta, 0.0, 1000.0], velocity=[rate, 0.0, 0.0],
                           effort=[0.0, 0.0, 0.08])
            m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
            m.header.frame_id = frame
            return m

        # a second writer copying the run's frame_id, stamped 1 us after each of the run's samples: DDS passes
        # it (the run id matches), the writer's GID does not
        copier = lst.node.create_publisher(JointState, T.JOINT_STATES,
                                           QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE))
        frames = ["", "/simulator#ffffffff:0", "x", RUN, "/simulator#0123abce:0"]
        for i, (ns, th, r) in enumerate(SAMPLES):
            pub.publish(sample(ns, th, r, OWN))
            if i < 3:
                continue
            if i == 3:  # the run (and its writer) followed; one foreign sample narrows the filter before the flood
                # starts; a node that never filters in DDS is caught by the warnings below
                pub.publish(sample(ns + 1, 1.6, 1.0, "/simulator#ffffffff:0"))
                with contextlib.suppress(AssertionError):
                    lst.wait(only_the_run, 20, "the filter")
                lst.hold(0.5)
            if node == "monitor":
                copier.publish(sample(ns + 1000, 1.6, 1.0, OWN))
            for j in range(20):
                # foreign: other ids, no id, a prefix of the run's id; future stamps (2^31 - 1 s)
                pub.publish(sample([2**31 - 1, ns + 1000 * j + 1][j % 2] * (1 if j % 2 else 1_000_000_000), 1.6,
                                   1.0, frames[(i + j) % len(frames)]))
            lst.spin()
        if node == "monitor":
            lst.wait(lambda: log.count("tether crossed the local horizontal") >= CROSSINGS, 60, "the crossings")
        else:
            lst.wait(lambda: log.count("controller rupp") >= 1, 5, "the controller's start line")
        # past the warnings' throttle (monitor 2 s, controller 5 s) from the first one, within the run's 5 s of
        # silence: foreign samples that reach the callback now are warned about once more
        last = SAMPLES[-1][0]
        for k in range(11 if node == "controller" else 5):
            pub.publish(sample(last + (k + 1) * 1000, SAMPLES[-1][1], SAMPLES[-1][2], OWN))  # the run goes on
            for j in range(20):
                pub.publish(sample(last + (k + 1) * 1000 + j + 1, 1.6, 1.0, frames[j % len(frames)]))
            lst.hold(0.5)
        lst.hold(1.0)
        text = log.text()
        assert log.count("tether crossed the local horizontal") == (CROSSINGS if node == "monitor" else 0), text
        assert log.count("sample of another run") == 1, text[-3000:]  # the one that narrowed the filter
        for foreign in ("sample without a run id", "not of the scenario's simulator"):
            assert foreign not in text, text[-3000:]
        assert node != "monitor" or "from another writer" in text
        assert "Traceback" not in text and only_the_run()
    finally:
        lst.close()


def test_a_bare_run_id_is_not_the_runs_own_number():
    """frame_id "<run_id>" (no ":<n>") is foreign to a followed "<run_id>:0", as DDS's LIKE '<run_id>:%' says."""
    f = RunFilter()
    assert f.classify(OWN, 0.0)[0] == NEW
    f.follow(OWN, 0.0)
    kind, why = f.classify(RUN, 0.1)
    assert kind == FOREIGN and why is not None and "earlier run" in why
    assert f.classify(OWN, 0.2)[0] == SAME


def test_a_copy_of_the_run_id_from_another_writer_is_foreign():
    """The writer (its GID) whose sample started the run is the run's; another writer of the same frame_id is
    foreign until the run has been silent RUN_SILENCE_S (a replay of its bag after it ended)."""
    w = _watch()
    own, copy = b"\x01" * 16, b"\x02" * 16
    events = []
    for k, (ns, th, r) in enumerate(SAMPLES):
        events += w.on_sample(ns, th, r, run=OWN, now_s=k * 0.01, publisher=own)[0]
        ev, why = w.on_sample(ns + 1000, 1.6, 1.0, run=OWN, now_s=k * 0.01, publisher=copy)
        assert ev == [] and why is not None and "another writer" in why
    assert len([e for e in events if e.kind is EventKind.CROSSING]) == CROSSINGS
    f = RunFilter()
    f.follow(OWN, 0.0, own)
    assert f.classify(OWN, 1.0, copy)[0] == FOREIGN and f.classify(OWN, 1.0, own)[0] == SAME
    assert f.classify(OWN, 1.0)[0] == SAME  # no GID given (a middleware without one): the other rules decide
    assert f.classify(OWN, 10.0, copy)[0] == SAME  # the run went silent: a replay of it is followed
