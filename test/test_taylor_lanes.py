"""The batch's lock-step lanes (core/integrators/taylor_lanes.py) against the single run, to the bit.

A lane must make exactly the arithmetic of run_adaptive (the same series, the same step rule, the same
crossing scan), so every member of a lane batch equals the scalar batch (run_batch: one run per set) bit for
bit, whatever the mix: librations, rotors, sets that cross many times, smooth-blend sets (the scalar run
inside the lane loop), runs too short for a step, and a batch that does not fill the last lanes.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from tether_sim.core.batch import simulate_batch
from tether_sim.core.integrators import batch_slack, taylor_lanes, taylor_run
from tether_sim.core.integrators.taylor import TWO_PI


def _sets(n: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(11)
    psi1 = rng.uniform(1.7, 1.95, n)
    c_night = rng.uniform(0.3, 2.8, n)
    c_day = np.minimum(c_night * rng.uniform(1.0, 1.15, n), 2.97)
    theta0 = np.arcsin(c_day / 3.0)
    w0 = np.zeros(n)
    w0[::7] = rng.uniform(-3.0, 3.0, w0[::7].size)  # rotors and hard kicks
    psi0 = -psi1
    orbits = rng.uniform(0.5, 6.0, n)
    orbits[5] = 0.0  # no step at all
    orbits[6] = 1e-15  # shorter than SNAP
    width = np.zeros(n)
    width[3::9] = 0.05  # smooth blends: the scalar fixed-step run
    step = np.radians(rng.choice([2.0, 10.0, 30.0], n))
    return theta0, w0, psi0, psi0 + TWO_PI * orbits, psi1, c_day, c_night, width, step


def _run(kernel: Callable[..., None], args: tuple[np.ndarray, ...], slack: bool = False) -> tuple[np.ndarray, ...]:
    """The kernel's outputs (first crossing, crossings, theta, theta', max |theta|[, slack Psi])."""
    n = args[0].size
    out = [np.full(n, -7.0) for _ in range(5)]
    ncross = np.full(n, -7, dtype=np.int64)
    kernel(*args, out[0], ncross, out[1], out[2], out[3], *out[4:] if slack else ())
    return (out[0], ncross, out[1], out[2], out[3], *out[4:]) if slack else (out[0], ncross, *out[1:4])


@pytest.mark.parametrize("n", [1, 3, 8, 9, 203])
def test_lanes_equal_the_single_runs_bit_for_bit(n: int) -> None:
    """Taut sets: the scalar batch (run_batch); slack ones (kicks through the horizontal): the single run with
    its slack search, which ends there (test_batch_slack.py)."""
    args = tuple(a[:n].copy() for a in _sets(max(n, 10)))
    ref = _run(taylor_run.run_batch, args)
    assert np.all(ref[1] >= 0)
    for kernel in (taylor_lanes.run_batch_lanes, taylor_lanes.run_batch_lanes_threads):
        got = _run(kernel, args, slack=True)
        taut = np.isnan(got[5])
        for a, b in zip(ref, got):
            assert np.array_equal(a[taut], b[taut], equal_nan=True), kernel.__name__
        for k in np.flatnonzero(~taut):
            one = batch_slack.single_with_slack(*(a[k] for a in args))
            assert np.array_equal(np.array([g[k] for g in got], float), np.array(one, float), equal_nan=True)
    if n == 203:  # the mix holds what it is meant to hold
        assert np.sum(ref[1] > 0) > 20 and np.sum(ref[1] == 0) > 20 and np.max(ref[1]) > 4
        assert 0 < np.sum(~taut) < 20


def test_series_lanes_equal_the_scalar_series() -> None:
    """Each column of the lanes' series is the scalar series of that lane, to the bit."""
    from tether_sim.core.integrators.taylor import series
    from tether_sim.core.integrators.taylor_adaptive import ADAPTIVE_ORDER

    rng = np.random.default_rng(3)
    n = ADAPTIVE_ORDER
    L = taylor_lanes.LANES
    for _ in range(50):
        th, w, c = rng.uniform(-3, 3, L), rng.uniform(-2, 2, L), rng.uniform(0, 2.99, L)
        u4, ju4, s4, co4 = (np.zeros((n + 2, L)) for _ in range(4))
        taylor_lanes.series_lanes(th, w, c, u4, ju4, s4, co4, np.zeros((3, L)))
        for q in range(L):
            u, s, co = np.empty(n + 2), np.empty(n + 2), np.empty(n + 2)
            series(th[q], w[q], c[q], n, u, s, co)
            assert np.array_equal(u[:n + 1], u4[:n + 1, q])


def test_simulate_batch_takes_the_lanes_and_keeps_the_single_run() -> None:
    """simulate_batch (lanes, threads or not) equals the scalar run of each set."""
    psi1, c_day, c_night = np.full(9, 1.79), np.linspace(0.6, 2.7, 9), np.linspace(0.5, 2.6, 9)
    b = simulate_batch(psi1, c_day, c_night, 9.0)
    b1 = simulate_batch(psi1, c_day, c_night, 9.0, threads=False)
    th0 = np.array([math.asin(c / 3.0) for c in c_day])
    args = (th0, np.zeros(9), -psi1, -psi1 + 9 * TWO_PI, psi1, c_day, c_night, np.zeros(9),
            np.full(9, math.radians(10.0)))
    ref = _run(taylor_run.run_batch, args)
    assert not np.any(b.slack)
    for r in (b, b1):
        assert np.array_equal(r.first_crossing_psi, ref[0], equal_nan=True)
        assert np.array_equal(r.n_crossings, ref[1])
        assert np.array_equal(r.theta_end, ref[2]) and np.array_equal(r.max_abs_theta, ref[4])
