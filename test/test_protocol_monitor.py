"""The monitor's protocol (tether_sim.protocol.monitor.Watch), ROS-free: events, levels, bounded work."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tether_sim.protocol.monitor import MAX_CROSSINGS_PER_SAMPLE, MAX_WAITING, EventKind, Watch


def test_watch_events_and_levels():
    w = Watch(math.radians(75.0), math.radians(30.0))
    assert w.on_sample(0, 0.1, 0.0) == ([], None) and w.status() is None  # waits for omega
    evs, why = w.on_scenario({"derived": {"omega_rad_s": 1e-3}})
    assert evs == [] and why is None and w.level == 0
    evs, _ = w.on_sample(10**9, 0.2, 0.0, phi=0.6, length=1000.0, tension=1.0)
    assert [e.kind for e in evs] == [EventKind.OUT_OF_PLANE] and w.level == 1
    evs, _ = w.on_sample(2 * 10**9, 0.2, 0.0, phi=0.0, length=1000.0, tension=-0.5)
    assert [e.kind for e in evs] == [EventKind.SLACK] and w.level == 2
    evs, _ = w.on_sample(3 * 10**9, math.pi, 1.0)
    assert [e.kind for e in evs] == [EventKind.CROSSING] and evs[0].ref == pytest.approx(math.pi / 2)


@pytest.mark.fuzz
@settings(deadline=None)
@given(st.lists(st.tuples(st.integers(0, 10**15), st.floats(allow_nan=True, allow_infinity=True, width=64),
                          st.floats(-1e6, 1e6), st.floats(allow_nan=True, allow_infinity=True)), max_size=80),
       st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)))
def test_watch_never_raises_and_work_is_bounded(samples, omega):
    w = Watch(math.radians(75.0), math.radians(30.0))
    if omega is not None:
        w.on_scenario({"derived": {"omega_rad_s": omega}})
    w.on_scenario([1, 2])
    w.on_scenario({"derived": 5})
    for stamp, theta, rate, tension in samples:
        evs, _ = w.on_sample(stamp, theta, rate, tension=tension)
        assert len(evs) <= MAX_CROSSINGS_PER_SAMPLE + 2
    assert len(w.waiting) <= MAX_WAITING


def test_watch_reset_and_duplicates():
    w = Watch(1.0, 1.0)
    w.on_scenario({"derived": {"omega_rad_s": 1.0}})
    w.on_sample(0, 1.5, 1.0)
    assert len(w.on_sample(10**8, 1.7, 1.0)[0]) == 1
    assert w.on_sample(10**8, 1.7, 1.0)[0] == []  # duplicate
    w.on_sample(0, 1.5, 1.0)  # stamp back: a new run
    assert w.crossings == 0 and len(w.on_sample(10**8, 1.7, 1.0)[0]) == 1


def test_a_foreign_sample_that_waited_for_the_scenario_says_why_it_was_ignored():
    """Samples before the scenario wait; judged once it comes, a foreign one among them keeps its reason."""
    w = Watch(math.radians(75.0), math.radians(30.0))
    assert w.on_sample(0, 0.1, 0.0, run="/simulator#0123abcd:0") == ([], None)
    assert w.on_sample(10**9, 0.2, 0.0, run="/simulator#ffffffff:0") == ([], None)  # waits, like the run's own
    evs, why = w.on_scenario({"derived": {"omega_rad_s": 1e-3}, "run_id": "/simulator#0123abcd", "run": 0})
    assert why is None and w.last is not None and w.last[0] == 0
    assert len(w.waited_ignored) == 1 and "another run '/simulator#ffffffff:0'" in w.waited_ignored[0]
    w.on_scenario({"derived": {"omega_rad_s": 1e-3}, "run_id": "/simulator#0123abcd", "run": 0})
    assert w.waited_ignored == []
