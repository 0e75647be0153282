"""The tension inside an extended Taylor step (core/integrators/taylor_tension.py): a dip of T below 0 that
comes back between two samples of one step is the slack event, on the library run and the Stepper alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.core.integrators import extended_taylor as et
from tether_sim.core.integrators import taylor_tension as tt
from tether_sim.core.results import SlackEvent
from tether_sim.core.simulation import Simulation

OMEGA = Simulation.from_scenario("paper_fig4").config.omega_rad_s
W0 = -1.9693268946108544  # the paper path's grazing swing (test_slack.py): g dips to -1e-5 and recovers
ROWS = (et.W, et.V, et.L, et.S, et.C, et.CP)


def _swing(step_deg: float, **over: float) -> Simulation:
    return Simulation.from_scenario("paper_fig4", orbits=0.2, step_deg=step_deg, initial_theta_deg=0.0,
                                    initial_theta_rate_rad_s=W0 * OMEGA, **over)


def _carried(la: float, lb: float, ay: float) -> np.ndarray:
    """The carried-step record _eval reads the arc's parameters from."""
    st = np.zeros(et.NST)
    st[et.LA], st[et.LB], st[et.AY] = la, lb, ay
    return st


def _steps(sim: Simulation):
    """The extended Taylor steps of the run's first arc: (start Psi, length, series) each."""
    pa, pb, qs, y0 = sim.extended_schedule()
    q = qs[0]
    la, lb, ay = q[0], q[1], -q[2] * abs(q[3]) * q[3]
    n = et.ORDER
    y, xa = y0.copy(), pa[0]
    while xa < pb[-1]:
        x = np.zeros((et.NROWS, n + 2))
        et.series(y, la, lb, ay, n, x)
        h = min(et.step_h(x, n), pb[-1] - xa)
        yield xa, h, x, (la, lb, ay)
        ye = np.empty(et.NSTATE)
        et._eval(x, n, h, _carried(la, lb, ay), ye)
        y, xa = ye, xa + h


def test_a_dip_between_two_samples_inside_one_taylor_step_is_the_slack_event() -> None:
    sim = _swing(2.0, initial_phi_deg=1e-12)
    assert sim.extended and sim.extended_taylor
    grid = np.arange(sim.psi_start, sim.psi_end, math.radians(2.0))
    n = et.ORDER
    found = []
    for xa, h, x, (la, lb, ay) in _steps(sim):
        dip = tt.first_dip(x, n, h, la, lb, ay, *ROWS, et.O2, et.CC)
        if dip < h:
            found.append((xa, h, x, dip, (la, lb, ay)))
    assert len(found) == 1
    xa, h, x, dip, (la, lb, ay) = found[0]
    def tension(t: float) -> float:
        return tt.tension_at(x, n, t, la, lb, ay, *ROWS)

    inside = [p - xa for p in grid if xa <= p <= xa + h]
    assert len(inside) >= 2 and all(tension(t) > 0.0 for t in [0.0, *inside, h])  # taut at every sample
    assert 0.0 < dip < h and tension(dip) <= 0.0 and tension(dip) > -1e-4 * 1000.0
    # the run stops there, at the event of the paper path (checked against scipy in test_slack.py)
    want = _swing(2.0).run().slack_events[0].psi_rad
    r = sim.run()
    assert [e.psi_rad for e in r.slack_events] == pytest.approx([want], abs=1e-10)
    st = sim.stepper()
    events = []
    while not st.done:
        a, b = st.peek()
        events += [e for e in st.advance(sim.model.step_density(a, b), 0.0) if isinstance(e, SlackEvent)]
    assert [e.psi_rad for e in events] == pytest.approx([want], abs=1e-10)


@pytest.mark.parametrize("step_deg", [10.0, 1.0])
def test_the_dip_is_the_slack_event_at_coarse_and_fine_samples(step_deg: float) -> None:
    """At 10-deg samples the RK8 steps from the schedule step holding the dip sample T too sparsely to see it;
    the event is the zero the Taylor polynomials hold, on the library run and the Stepper alike (to the bit)."""
    want = _swing(2.0).run().slack_events[0].psi_rad
    assert_the_slack_event(_swing(step_deg, initial_phi_deg=1e-12), want)


def assert_the_slack_event(sim: Simulation, want: float) -> None:
    """The run's one slack event is at ``want`` (1e-10 rad), taut before it, the run's end; the Stepper (no reel
    command) gives the same events and end state to the bit."""
    r = sim.run()
    assert [e.psi_rad for e in r.slack_events] == pytest.approx([want], abs=1e-10)
    assert r.tension_n[-1] <= 0.0 < r.tension_n[:-1].min() and r.psi[-1] == r.slack_events[0].psi_rad
    st = sim.stepper()
    events = []
    while not st.done:
        a, b = st.peek()
        events += [e for e in st.advance(sim.model.step_density(a, b)) if isinstance(e, SlackEvent)]
    assert events == r.slack_events
    assert (st.theta, st.theta_prime, st.phi, st.length_m) == (r.theta[-1], r.theta_prime[-1], r.phi[-1],
                                                              r.length_m[-1])


def test_the_tension_of_the_check_is_the_samples_tension_to_the_bit() -> None:
    rng = np.random.default_rng(4)
    n = et.ORDER
    for _ in range(40):
        y = np.array([rng.uniform(-3, 3), rng.uniform(-2, 2), rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3),
                      rng.uniform(500, 5000)])
        la, lb, ay = rng.uniform(-2, 2), rng.uniform(-1e-3, 1e-3), rng.uniform(-3e3, 0)
        x = np.zeros((et.NROWS, n + 2))
        et.series(y, la, lb, ay, n, x)
        for t in rng.uniform(0, et.step_h(x, n), 5):
            ye = np.empty(et.NSTATE)
            assert tt.tension_at(x, n, t, la, lb, ay, *ROWS) == et._eval(x, n, t, _carried(la, lb, ay), ye)


def test_the_interval_bound_is_below_the_tension_in_its_box() -> None:
    rng = np.random.default_rng(8)
    for _ in range(2000):
        w, v, s = rng.uniform(-3, 3), rng.uniform(-1, 1), rng.uniform(-1, 1)
        c, cp = math.copysign(math.sqrt(1 - s * s), rng.uniform(-1, 1)), rng.uniform(0.5, 1.0)
        ln, la, lb, ay = rng.uniform(100, 2000), rng.uniform(-5, 5), rng.uniform(-1e-3, 1e-3), rng.uniform(-3e3, 3e3)
        d = rng.uniform(0, 0.3, 6) * np.array([1, 1, 50, 1, 1, 1])
        low = tt.tension_low(w, v, ln, s, c, cp, *d, la, lb, ay)
        for _ in range(5):
            e = rng.uniform(-1, 1, 6) * d
            ww, vv, ll = w + e[0], v + e[1], ln + e[2]
            ss, cc, pp = (float(np.clip(z, -1, 1)) for z in (s + e[3], c + e[4], cp + e[5]))
            t = (ll * (vv * vv + pp * pp * (1 + ww) ** 2 + 3 * pp * pp * cc * cc - 1) - lb * (la + lb * ll)
                 - ay * pp * ss)
            assert t >= low - 1e-9 * abs(t)


def test_a_taut_step_is_certified_without_a_scan() -> None:
    """The paper's libration on the extended model: no step is cut."""
    sim = Simulation.from_scenario("paper_fig4", orbits=2.0, initial_phi_deg=1e-12)
    n = et.ORDER
    for _, h, x, (la, lb, ay) in _steps(sim):
        assert tt.first_dip(x, n, h, la, lb, ay, *ROWS, et.O2, et.CC) == h
