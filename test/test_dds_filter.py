"""The DDS content filter's policy and handover (tether_sim.protocol.dds_filter), ROS-free: the filter changes only
after foreign traffic, a silent run opens it again, and two subscriptions' streams are joined without a sample
lost, twice or out of its writer's order."""

from __future__ import annotations

import random

from hypothesis import given, settings
from hypothesis import strategies as st

from tether_sim.protocol.dds_filter import HANDOVER_QUIET_S, OPEN, FilterPolicy, Handover, passes
from tether_sim.protocol.run import FOREIGN, RunFilter, run_frame_id

RUN = "/simulator#0123abcd"
OWN = run_frame_id(RUN, 0)


def _take(runs: RunFilter, frame: str, now_s: float) -> None:
    if runs.classify(frame, now_s)[0] != FOREIGN:
        runs.follow(frame, now_s)


def test_the_filter_stays_open_for_a_run_alone():
    """The common case: a run (its scenario, its samples, a reset) and nothing else never changes the filter."""
    runs = RunFilter(silence_s=5.0)
    policy = FilterPolicy(runs)
    assert policy.initial() == OPEN
    runs.expected = RUN
    for k in range(3000):
        _take(runs, run_frame_id(RUN, k // 1000), k * 0.001)
        assert policy.wanted(k * 0.001) == OPEN
    assert runs.foreign == 0


def test_a_foreign_sample_narrows_it_and_a_silent_run_opens_it_again():
    runs = RunFilter(silence_s=5.0)
    policy = FilterPolicy(runs)
    _take(runs, OWN, 0.0)
    _take(runs, "/simulator#ffffffff:0", 0.1)  # foreign
    assert runs.foreign == 1 and policy.wanted(0.2) == (RUN, False)
    _take(runs, OWN, 1.0)
    assert policy.wanted(5.9) == (RUN, False)
    assert policy.wanted(6.1) == OPEN  # silent for more than 5 s: any run may be followed
    _take(runs, "/simulator#ffffffff:0", 7.0)  # followed now (the RunFilter says so): the filter stays open
    assert policy.wanted(7.1) == OPEN
    _take(runs, OWN, 7.2)  # the earlier simulator is foreign to the new run: narrowed to the new one
    assert policy.wanted(7.3) == ("/simulator#ffffffff", False)


def test_a_pinned_run_is_the_filter_from_the_start_and_a_scenario_before_the_run():
    runs = RunFilter()
    runs.pin(RUN)
    assert FilterPolicy(runs).initial() == (RUN, False) == FilterPolicy(runs).wanted(0.0)
    for strict, without_id in ((False, True), (True, False)):
        runs = RunFilter(strict=strict)
        policy = FilterPolicy(runs)
        runs.expected = RUN
        assert policy.wanted(0.0) == OPEN  # the scenario's id alone does not narrow it
        _take(runs, "/simulator#ffffffff:0", 0.1)  # not the scenario's simulator: foreign
        assert policy.wanted(0.2) == (RUN, without_id)  # samples without an id are the run's unless strict


def test_a_new_runfilter_starts_with_the_filter_open():
    policy = FilterPolicy(RunFilter())
    _take(policy.runs, OWN, 0.0)
    _take(policy.runs, "", 0.1)
    assert policy.foreign_seen
    policy.runs = RunFilter()  # a controller's parameters changed: a new session
    assert not policy.foreign_seen and policy.wanted(0.2) == OPEN


def test_passes_is_the_dds_like_filter():
    assert passes(OPEN, "anything") and passes(OPEN, "")
    assert passes((RUN, False), OWN) and passes((RUN, False), RUN + ":12")
    assert not passes((RUN, False), RUN) and not passes((RUN, False), "") and not passes((RUN, False), "x" + OWN)
    assert passes((RUN, True), "") and not passes((RUN, True), "/simulator#0123abce:0")
    assert passes(("a%b", False), "aXb:0") and not passes(("a%b", False), "aXYb:0")  # '%' in an id: one char


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), narrow=st.booleans(), join_at=st.integers(0, 300))
def test_the_handover_delivers_each_sample_once_in_its_writers_order(seed, narrow, join_at):
    """Two writers (the run's, interleaving foreign samples, and a foreign one); the old subscription takes every
    sample its filter passes, the new one those its filter passes from ``join_at`` on; the executor interleaves
    the two queues at random.  Delivered: every sample of either filter once, each writer's stream in order."""
    rng = random.Random(seed)
    own, other = (RUN, False), OPEN
    old_f, new_f = (other, own) if narrow else (own, other)
    run_w, foreign_w = b"\x01" * 16, b"\x02" * 16
    stream = []  # (gid, seq, frame)
    seqs = {run_w: 0, foreign_w: 0}
    for _ in range(400):
        gid = run_w if rng.random() < 0.8 else foreign_w
        frame = OWN if gid == run_w and rng.random() < 0.9 else "/simulator#ffffffff:0"
        seqs[gid] += 1
        stream.append((gid, seqs[gid], frame))
    old_q = [s for s in stream if passes(old_f, s[2])]
    new_q = [s for s in stream[join_at:] if passes(new_f, s[2])]
    h: Handover[tuple[bytes, int, str]] = Handover(old_f, 0.0)
    out: list[tuple[bytes, int, str]] = []
    t = 0.0
    while old_q or new_q:
        t += 0.001
        if new_q and (not old_q or rng.random() < 0.5):
            s = new_q.pop(0)
            out += h.from_new(s[0], s[1], s[2], s)
        else:
            s = old_q.pop(0)
            out += h.from_old(s[0], s[1], s, t)
        if h.finished and rng.random() < 0.3:
            old_q = []  # the old subscription destroyed
    out += h.done(t + HANDOVER_QUIET_S, lambda: True)
    assert h.finished
    for gid in (run_w, foreign_w):
        for old_passes in (True, False):
            got = [s[1] for s in out if s[0] == gid and passes(old_f, s[2]) == old_passes]
            assert got == sorted(set(got))  # once, in order
    both = {s for s in stream if passes(new_f, s[2]) and passes(old_f, s[2])}
    assert both <= set(out)  # nothing the run's filter passes is lost
    assert {s for s in stream[join_at:] if passes(new_f, s[2])} <= set(out)
    assert set(out) <= {s for s in stream if passes(old_f, s[2])} | set(stream[join_at:])


def test_the_streams_join_when_the_old_one_is_ahead_or_just_behind():
    """The old subscription takes each sample first (the usual order in one executor): the first sample the new
    one takes ends the handover; the new one first: it is held until the old one has taken the one before."""
    g = b"\x01" * 16
    ahead: Handover[int] = Handover(OPEN, 0.0)
    assert ahead.from_old(g, 1, 1, 0.0) == [1] and ahead.from_old(g, 2, 2, 0.0) == [2]
    assert ahead.from_new(g, 2, OWN, 2) == [] and ahead.finished
    assert ahead.from_new(g, 3, OWN, 3) == [3] and ahead.from_old(g, 3, 3, 0.0) == []
    behind: Handover[int] = Handover(OPEN, 0.0)
    assert behind.from_old(g, 1, 1, 0.0) == [1]
    assert behind.from_new(g, 3, OWN, 3) == [] and behind.from_new(g, 4, OWN, 4) == [] and not behind.finished
    assert behind.from_old(g, 2, 2, 0.0) == [2, 3, 4] and behind.finished


def test_a_quiet_old_subscription_ends_the_handover_once_the_new_one_matched():
    h: Handover[int] = Handover(OPEN, 0.0)
    assert h.done(HANDOVER_QUIET_S / 2, lambda: True) == [] and not h.finished
    assert h.done(HANDOVER_QUIET_S, lambda: False) == [] and not h.finished  # the new one not matched yet
    assert h.done(HANDOVER_QUIET_S, lambda: True) == [] and h.finished
