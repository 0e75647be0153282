"""simulate_batch and the slack tether: a member whose tension reaches 0 ends there exactly as its single run.

The reference is :meth:`Simulation.run` itself (its paper-path slack search, checked against scipy in
test_slack.py): the event, the state there, the crossings and max |theta| up to it, to the bit, whichever
lane or thread the member runs in and whatever members share its lanes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.core.batch import simulate_batch
from tether_sim.core.integrators import batch_slack, taylor_run
from tether_sim.core.integrators.taylor import TWO_PI
from tether_sim.core.simulation import Simulation


def _sim(density: str = "two_level", **over: float) -> Simulation:
    return Simulation.from_scenario("paper_fig4", density_model=density, **over)


def _batch_of(sims: list[Simulation], orbits: float, fill: int = 11, threads: bool = True):
    """The sims' sets, each at its own start, between ``fill`` taut paper sets (the lanes hold a mix)."""
    base = _sim()
    members = [(s.psi1, s.c_day, s.c_night, s.theta_start, s.theta_prime_start, s.psi_start, s.model.width_rad,
                s.step_rad) for s in sims]
    taut = [(base.psi1, base.c_day * f, base.c_night * f, math.asin(base.c_day * f / 3), 0.0, base.psi_start, 0.0,
             base.step_rad) for f in np.linspace(0.3, 1.0, fill)]
    rows = np.array(taut[: fill // 2] + members + taut[fill // 2:])
    psi1, cd, cn, th0, w0, p0, width, step = rows.T
    r = simulate_batch(psi1, cd, cn, orbits, step, theta0=th0, theta_prime0=w0, psi0=p0, width_rad=width,
                       threads=threads)
    return r, fill // 2


def _assert_is_single_run(r, i: int, res) -> None:
    """Member ``i`` of batch ``r`` against the single run ``res`` (to the bit)."""
    assert res.slack_events, "the reference run must go slack"
    ev = res.slack_events[0]
    assert r.slack[i] and r.slack_psi[i] == ev.psi_rad
    assert r.slack_orbit[i] == pytest.approx(ev.orbit, abs=1e-12)
    assert r.theta_end[i] == res.theta[-1] and r.theta_prime_end[i] == res.theta_prime[-1]
    assert r.n_crossings[i] == len(res.crossings)
    if res.crossings:
        assert r.first_crossing_psi[i] == res.crossings[0].psi_rad
    else:
        assert math.isnan(r.first_crossing_psi[i])
    assert r.max_abs_theta[i] == res.max_abs_theta


@pytest.mark.parametrize("density", ["two_level", "smooth"])
def test_a_member_that_goes_slack_ends_at_its_single_runs_event(density: str) -> None:
    """Swings through theta = 0 at theta' = -2 .. -2.5 omega are slack at orbit ~0.05: the batch members say so."""
    om = _sim().config.omega_rad_s
    sims = [_sim(density, orbits=2.0, initial_theta_deg=0.0, initial_theta_rate_rad_s=-f * om)
            for f in (2.0, 2.2, 2.5)]
    refs = [s.run() for s in sims]
    for threads in (True, False):
        r, at = _batch_of(sims, 2.0, threads=threads)
        for j, res in enumerate(refs):
            _assert_is_single_run(r, at + j, res)
        others = np.ones(r.slack.size, bool)
        others[at:at + len(sims)] = False
        assert not np.any(r.slack[others])  # the taut paper sets around them
        assert np.all(np.isnan(r.slack_orbit[others]))


def test_a_member_that_crosses_then_goes_slack_keeps_only_its_crossings_before() -> None:
    """Day drag 1.6 x the night's: the tether rotates (8 crossings), then goes slack at orbit ~5.7."""
    sim = _sim(orbits=10.0, step_deg=5.0, rho_day_kg_m3=1.017e-9, rho_night_kg_m3=6.381e-10)
    res = sim.run()
    assert len(res.crossings) >= 3 and res.slack_events and res.slack_events[0].orbit > 5.0
    assert res.crossings[-1].psi_rad <= res.slack_events[0].psi_rad
    r, at = _batch_of([sim], 10.0, fill=20)
    _assert_is_single_run(r, at, res)
    # the run integrated on past the event (the rigid rod of Eq. 1, no slack search) is another answer
    out = [np.empty(1) for _ in range(4)]
    nx = np.empty(1, dtype=np.int64)
    taylor_run.run_batch(np.array([sim.theta_start]), np.array([sim.theta_prime_start]), np.array([sim.psi_start]),
                         np.array([sim.psi_end]), np.array([sim.psi1]), np.array([sim.c_day]),
                         np.array([sim.c_night]), np.zeros(1), np.array([sim.step_rad]), out[0], nx, *out[1:])
    assert nx[0] > r.n_crossings[at] and out[1][0] != r.theta_end[at]


def test_a_member_that_starts_slack_is_flagged_at_its_start() -> None:
    """theta = 86 deg moving at theta' = -1: T < 0 at Psi0.  The batch flags it there (Simulation refuses it)."""
    psi1, c = 1.79, 0.5
    th0 = math.radians(86.0)
    assert batch_slack.single_with_slack(th0, -1.0, -psi1, -psi1 + TWO_PI, psi1, c, c, 0.0, 0.1)[5] == -psi1
    r = simulate_batch(np.full(10, psi1), np.full(10, c), np.full(10, c), 1.0,
                       theta0=np.r_[np.full(9, math.asin(c / 3)), th0], theta_prime0=np.r_[np.zeros(9), -1.0])
    assert r.slack.tolist() == [False] * 9 + [True]
    assert r.slack_psi[9] == -psi1 and r.slack_orbit[9] == 0.0
    assert r.n_crossings[9] == 0 and math.isnan(r.first_crossing_psi[9])
    assert r.theta_end[9] == th0 and r.theta_prime_end[9] == -1.0 and r.max_abs_theta[9] == th0


def test_lanes_threads_and_serial_agree_on_a_mix_with_slack_members() -> None:
    """Hard kicks (theta' in [-3, 3]) make about a quarter of the sets slack; every layout gives the same."""
    rng = np.random.default_rng(5)
    n = 203
    psi1 = rng.uniform(1.7, 1.95, n)
    c_night = rng.uniform(0.3, 2.8, n)
    c_day = np.minimum(c_night * rng.uniform(1.0, 1.15, n), 2.97)
    th0 = np.arcsin(c_day / 3)
    w0 = rng.uniform(-3.0, 3.0, n)
    width = np.where(np.arange(n) % 9 == 3, 0.05, 0.0)
    a = simulate_batch(psi1, c_day, c_night, 3.0, theta0=th0, theta_prime0=w0, width_rad=width)
    b = simulate_batch(psi1, c_day, c_night, 3.0, theta0=th0, theta_prime0=w0, width_rad=width, threads=False)
    assert 20 < int(a.slack.sum()) < n - 20
    for f in ("first_crossing_psi", "n_crossings", "theta_end", "theta_prime_end", "max_abs_theta", "slack_psi"):
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    for k in range(n):  # and each is the single run with its slack search
        one = batch_slack.single_with_slack(th0[k], w0[k], -psi1[k], -psi1[k] + 3 * TWO_PI, psi1[k], c_day[k],
                                            c_night[k], width[k], math.radians(10.0))
        got = (a.first_crossing_psi[k], a.n_crossings[k], a.theta_end[k], a.theta_prime_end[k],
               a.max_abs_theta[k], a.slack_psi[k])
        assert np.array_equal(np.array(got, float), np.array(one, float), equal_nan=True)
