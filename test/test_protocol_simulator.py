"""The simulator's protocol (tether_sim.protocol.simulator.Lockstep), ROS-free with an injected clock:
milliseconds per case, properties checked by hypothesis."""

from __future__ import annotations

import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tether_sim.protocol.simulator import LATE_S, QUIET_S, RESEND_S, ActionKind, Lockstep, LockstepConfig

DT = 10.0  # sim seconds per step of the test schedule
H = 0.01  # Psi per step


class Driver:
    """Plays the node: carries out the actions of ``lock`` against a schedule of equal steps."""

    def __init__(self, lock: Lockstep, steps: int = 50):
        self.lock, self.steps, self.k = lock, steps, 0
        self.stepped: list[tuple[int, float, float | None, float]] = []  # (request number, rho, command, now)
        self.sent: list[int] = []
        self.logs: list[str] = []
        self.started_at: float | None = None
        self.resets = 0

    def next_step(self):
        return self.k * H, (self.k + 1) * H, self.k * DT, (self.k + 1) * DT

    def pump(self, now: float, internal_rho: float = 1e-9) -> None:
        for _ in range(1000):
            a = self.lock.poll(now, self.k * DT, self.next_step)
            if a.kind is ActionKind.WAIT:
                return
            if a.kind is ActionKind.PREPARE:
                self.logs.append(f"prepare internal={a.internal}")
            elif a.kind in (ActionKind.LOG, ActionKind.START):
                self.logs.append(a.text)
                if a.kind is ActionKind.START:
                    self.started_at = now
                    self.lock.published(0, now)
            elif a.kind is ActionKind.RESET:
                self.k = 0
                self.resets += 1
                self.lock.reset_applied(now, False)
                self.lock.published(0, now)
            elif a.kind is ActionKind.REQUEST:
                self.sent.append(a.request.number)
                if a.internal:
                    self.lock.answer_internally(a.request.number, internal_rho)
            elif a.kind is ActionKind.RESEND:
                self.sent.append(a.request.number)
            elif a.kind is ActionKind.STEP:
                self.stepped.append((a.request.number, a.rho, a.command, now))
                self.k += 1
                self.lock.stepped(self.k >= self.steps)
                self.lock.published(int(self.k * DT * 1e9), now)
        raise AssertionError("poll never waits")


T0 = 2 * QUIET_S  # the start gate (start_wait_s 0): quiet, then the source's writers matched


def start(d: Driver) -> None:
    d.pump(QUIET_S)
    d.pump(T0)


def make(now: float = 0.0, **kw) -> Lockstep:
    kw.setdefault("start_wait_s", 0.0)
    return Lockstep("sim#1", now, LockstepConfig(**kw))


def test_alone_uses_the_internal_model_and_runs_to_the_end():
    lock = make(start_wait_s=1.0)
    d = Driver(lock, steps=20)
    d.pump(0.5)
    assert d.started_at is None  # the start gate: discovery settles first
    d.pump(1.0 + QUIET_S)
    assert d.started_at is None and d.logs == ["prepare internal=True"]
    d.pump(1.0 + 2 * QUIET_S)
    assert d.started_at is not None and "internal model" in d.logs[1]
    assert len(d.stepped) == 20 and lock.done
    assert [s[0] for s in d.stepped] == list(range(1, 21))


def test_start_gate_waits_for_subscribers_within_a_bound():
    lock = make(wait_for_subscribers=2, start_timeout_s=5.0)
    d = Driver(lock, steps=3)
    lock.graph(0.1, 0, 1)
    d.pump(1.0)
    assert d.started_at is None
    lock.graph(1.1, 0, 2)
    d.pump(1.1 + QUIET_S / 2)
    assert d.started_at is None  # a subscription just matched: quiet first
    d.pump(1.1 + QUIET_S)
    d.pump(1.1 + 2 * QUIET_S)
    assert d.started_at is not None
    late = make(wait_for_subscribers=5, start_timeout_s=2.0)
    d2 = Driver(late, steps=3)
    d2.pump(2.0)
    d2.pump(2.0 + QUIET_S)
    assert d2.started_at == 2.0 + QUIET_S and any("0 of 5 subscriptions" in t for t in d2.logs)


def test_external_source_present_at_start_lockstep_and_identity():
    lock = make(density_source="auto")
    lock.graph(0.0, 1, 0)
    d = Driver(lock, steps=5)
    start(d)
    assert "external" in d.logs[1] and d.sent == [1] and not d.stepped
    assert lock.on_density("other#9", 1, 1e-9) is not None  # a foreign reply never drives a step
    assert lock.on_density("sim#1", 2, 1e-9) is not None  # nor a reply to another request
    assert lock.on_density("sim#1", 1, math.nan) is not None
    assert lock.on_density("sim#1", 1, 2e-9) is None
    assert lock.on_density("sim#1", 1, 3e-9) is not None  # a second answer is not taken
    d.pump(T0)
    assert d.stepped == [(1, 2e-9, None, T0)] and d.sent == [1, 2]
    assert lock.on_density("sim#1", 1, 2e-9) == ""  # late duplicate of an answered request: silent


def test_source_appearing_takes_over_and_vanishing_holds():
    lock = make(density_source="auto", density_timeout_s=1.0)
    d = Driver(lock, steps=100)
    lock.graph(0.0, 0, 0)
    d.pump(T0)  # internal: the whole run would go at once; stop it after a few steps by pausing
    lock2 = make(density_source="auto", density_timeout_s=1.0)
    d2 = Driver(lock2, steps=100)
    lock2.pause()
    start(d2)
    assert d2.started_at is not None and not d2.stepped
    lock2.graph(0.3, 1, 0)  # a density node appears
    lock2.resume(0.3, 0.0)
    d2.pump(0.3)
    assert d2.sent == [1] and not d2.stepped and any("now external" in t for t in d2.logs)
    lock2.graph(0.4, 0, 0)  # ... and vanishes: hold (no step), re-send, warn after the timeout, never internal
    for now in (0.4, 0.6, 0.9, 1.4):
        d2.pump(now)
    assert not d2.stepped and d2.sent.count(1) >= 3
    assert any("holding until a density source answers" in t and "density_source to internal" in t
               for t in d2.logs)
    lock2.set_source("internal")  # the documented way on: the open request is dropped and answered internally
    d2.pump(1.5)
    assert len(d2.stepped) == 100 - 0 and d2.stepped[0][0] == 2


def test_pause_resume_reset():
    lock = make(density_source="external")
    d = Driver(lock, steps=10)
    start(d)
    lock.on_density("sim#1", 1, 1e-9)
    lock.pause()
    d.pump(T0)
    assert d.stepped == [(1, 1e-9, None, T0)] and d.sent == [1]  # the answered step completes, no new one
    lock.resume(1.0, DT)
    d.pump(1.0)
    assert d.sent == [1, 2]
    lock.reset()
    d.pump(1.1)
    assert d.resets == 1 and d.k == 0 and d.sent[-1] == 3  # the open request 2 is dropped, a new one goes out
    assert lock.on_density("sim#1", 2, 1e-9) == ""  # its reply, arriving late, is ignored
    lock.on_density("sim#1", 3, 1e-9)
    d.pump(1.2)
    assert d.stepped[-1][0] == 3 and d.k == 1


def test_pacing_and_no_catch_up_burst():
    lock = make(density_source="internal", realtime_factor=100.0)  # DT = 10 s sim -> 0.1 s wall per step
    d = Driver(lock, steps=10)
    start(d)
    assert not d.stepped
    d.pump(T0 + 0.1)
    d.pump(T0 + 0.15)
    assert len(d.stepped) == 1
    d.pump(T0 + 0.2)
    assert len(d.stepped) == 2
    d.pump(T0 + 5.0)  # a stall of ~5 s: one late step re-anchors, not 48 at once
    assert len(d.stepped) == 3
    d.pump(T0 + 5.05)
    assert len(d.stepped) == 3
    assert LATE_S < 5.0


def test_reel_command_lockstep_timeout_and_refusals():
    lock = make(density_source="internal", reel_rate_source="command", density_timeout_s=1.0,
                max_reel_rate_m_s=10.0)
    d = Driver(lock, steps=10)
    start(d)
    assert not d.stepped  # waits for the command answering the initial sample (stamp 0)
    assert lock.on_command(5, 0.1, 0.3) is not None  # another sample's stamp
    assert lock.on_command(0, math.inf, 0.3) is not None
    assert lock.on_command(0, 11.0, 0.3) is not None
    assert lock.on_command(0, 0.5, 0.3) is None
    assert lock.on_command(0, 0.7, 0.3) is not None  # one command per sample
    d.pump(0.3)
    assert d.stepped == [(1, 1e-9, 0.5, 0.3)]
    d.pump(0.5)
    assert len(d.stepped) == 1  # waits for the command of sample 1
    d.pump(1.3)  # the controller is silent for the timeout: safe command 0, and the run goes on
    assert any("safe reel rate 0" in t for t in d.logs)
    assert [s[2] for s in d.stepped[1:]] == [0.0] * (len(d.stepped) - 1) and len(d.stepped) == 10


def test_reset_reapplies_gate_free_and_keeps_numbers_increasing():
    lock = make(density_source="internal")
    d = Driver(lock, steps=3)
    start(d)
    lock.reset()
    d.pump(1.0)
    assert [s[0] for s in d.stepped] == [1, 2, 3, 4, 5, 6]


events = st.one_of(
    st.tuples(st.just("reply"), st.sampled_from(["sim#1", "sim#2", ""]), st.integers(-2, 40),
              st.sampled_from([1e-9, 0.0, -1.0, math.nan, math.inf, 1e308])),
    st.tuples(st.just("reply_open"), st.sampled_from([1e-9, 2e-9])),
    st.tuples(st.just("pause")), st.tuples(st.just("resume")), st.tuples(st.just("reset")),
    st.tuples(st.just("graph"), st.integers(0, 2), st.integers(0, 3)),
    st.tuples(st.just("tick"), st.floats(0.0, 3.0)),
    st.tuples(st.just("source"), st.sampled_from(["auto", "internal", "external"])),
    st.tuples(st.just("command"), st.floats(allow_nan=True, allow_infinity=True), st.booleans()),
)


def _answer(lock, ev, now, accepted, reel):
    """Feed a density reply or a reel command; accepted replies go to ``accepted`` (number -> rho)."""
    kind = ev[0]
    if kind == "reply":
        if lock.on_density(ev[1], ev[2], ev[3]) is None:
            assert ev[1] == "sim#1" and math.isfinite(ev[3]) and ev[3] >= 0
            accepted[ev[2]] = ev[3]
    elif kind == "reply_open" and lock.open is not None:
        if lock.on_density("sim#1", lock.open.number, ev[1]) is None:
            accepted[lock.open.number] = ev[1]
    elif kind == "command":
        stamp = lock._awaiting if ev[2] and lock._awaiting is not None else 123
        reason = lock.on_command(stamp, ev[1], now)
        if reason is None:
            assert math.isfinite(ev[1]) and abs(ev[1]) <= 10.0 and reel == "command"


def _apply(lock, d, ev, now, accepted, reel):
    """Feed one event of the fuzzed sequence to the lockstep; the wall time after it."""
    kind = ev[0]
    if kind in ("reply", "reply_open", "command"):
        _answer(lock, ev, now, accepted, reel)
    elif kind == "pause":
        lock.pause()
        n = len(d.stepped)
        d.pump(now)
        d.pump(now + 10.0)
        d.pump(now + 20.0)
        assert len(d.stepped) <= n + 1  # at most the step already asked for completes (paced)
        now += 20.0
    elif kind == "resume":
        lock.resume(now, d.k * DT)
    elif kind == "reset":
        lock.reset()
    elif kind == "graph":
        lock.graph(now, ev[1], ev[2])
    elif kind == "tick":
        now += ev[1]
    elif kind == "source":
        lock.set_source(ev[1])
    return now


@pytest.mark.fuzz
@settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(events, max_size=60), st.sampled_from(["auto", "internal", "external"]),
       st.sampled_from(["schema", "command"]), st.sampled_from([0.0, 50.0]))
def test_properties_under_any_event_sequence(evs, source, reel, rtf):
    """Whatever arrives: a step only follows an accepted reply (or an internal answer) to its own open request,
    request numbers only grow, nothing steps while paused or before the gate, and poll never raises."""
    lock = make(0.0, density_source=source, reel_rate_source=reel, realtime_factor=rtf, density_timeout_s=1.0,
                start_wait_s=0.5, max_reel_rate_m_s=10.0)
    d = Driver(lock, steps=30)
    now, accepted, internal_answers = 0.0, {}, set()
    real_answer = lock.answer_internally

    def spy(number, rho):
        internal_answers.add(number)
        real_answer(number, rho)

    lock.answer_internally = spy
    for ev in evs:
        now = _apply(lock, d, ev, now, accepted, reel)
        d.pump(now)
        if d.stepped:
            assert d.started_at is not None and d.started_at >= 0.5 + QUIET_S - 1e-12
    numbers = [s[0] for s in d.stepped]
    assert numbers == sorted(numbers) and len(set(numbers)) == len(numbers)
    for number, rho, command, _t in d.stepped:
        assert number in internal_answers or accepted.get(number) == rho
        assert (command is None) == (reel == "schema")
    assert all(n == i + 1 for i, n in enumerate(sorted(set(d.sent))))


def test_resend_period():
    lock = make(density_source="external")
    d = Driver(lock, steps=3)
    start(d)
    d.pump(T0 + RESEND_S * 0.5)
    d.pump(T0 + RESEND_S)
    assert d.sent == [1, 1]


def test_configure_applies_the_settings_at_once_and_the_reel_source_at_the_reset():
    """One call sets every lockstep setting; reel_rate_source and max_reel_rate_m_s wait for the next run."""
    lock = make(density_source="internal", realtime_factor=100.0)  # DT = 10 s sim -> 0.1 s wall per step
    d = Driver(lock, steps=30)
    start(d)
    assert len(d.stepped) <= 1  # paced
    cfg = LockstepConfig(density_source="internal", density_timeout_s=5.0, command_timeout_s=7.0,
                         realtime_factor=0.0, start_wait_s=0.0, reel_rate_source="command", max_reel_rate_m_s=1.0)
    lock.configure(cfg, T0, d.k * DT)
    assert lock.config is cfg and lock.config.command_wait_s == 7.0
    assert lock.reel == "schema" and lock.max_reel_rate_m_s == math.inf  # this run keeps its reel source
    assert lock.on_command(0, 0.1, T0) == "reel_rate_source is schema: commands are not used"
    d.pump(T0 + 0.01)  # as fast as possible now: the rest of the run at once
    assert len(d.stepped) == 30
    lock.reset()
    d.pump(T0 + 0.02)
    assert d.resets == 1 and lock.reel == "command" and lock.max_reel_rate_m_s == 1.0
    with pytest.raises(ValueError, match="density_source must be one of"):
        LockstepConfig(density_source="elsewhere")


def test_from_values_takes_the_simulators_schema_parameters():
    from tether_sim.config.schema import defaults

    v = defaults()
    cfg = LockstepConfig.from_values(v)
    assert (cfg.density_source, cfg.density_timeout_s, cfg.command_timeout_s, cfg.reel_rate_source) == (
        v["density_source"], v["density_timeout_s"], v["command_timeout_s"], v["reel_rate_source"])
    assert cfg.max_reel_rate_m_s == v["controller_max_reel_rate_m_s"]
