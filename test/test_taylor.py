"""The adaptive Taylor steps of tether_sim.core.integrators.taylor against a sharp, independent reference.

The reference here is an 80-bit (numpy longdouble, eps 1.1e-19) Taylor integrator written in this file:
it builds the series from z = exp(i theta) and exp(2 i theta) (Eq. 1 as theta'' = C Re z - 3/2 Im z^2),
not from the package's sin/cos/product recurrences, takes fixed steps of <= 0.1 rad at order 30 on the
arcs of test/scipy_reference.arc_bounds (switches recomputed from the geometry), and finds crossings by
Newton on its own polynomials.  Its truncation term is below 1e-25 per step, so its error over the
Fig. 4 run is far below the 1e-13 rad asked of the package.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy_reference import arc_bounds

from tether_sim.core.batch import simulate_batch
from tether_sim.core.integrators import taylor as kernels
from tether_sim.core.integrators import taylor_adaptive
from tether_sim.core.schedule import arc_steps, next_switch
from tether_sim.core.simulation import Simulation

LD = np.longdouble
PI_LD = LD("3.14159265358979323846264338327950288")
REF_STEP_RAD = 0.1
REF_ORDER = 30


def ld_series(theta: np.longdouble, w: np.longdouble, c: np.longdouble, n: int) -> np.ndarray:
    """Taylor coefficients u[0..n] of theta from the series of z = e^{i theta} and z2 = e^{2 i theta}.

    With z = x + i y: k z_k = i sum_j j u_j z_{k-j}, so k x_k = -sum j u_j y_{k-j}, k y_k = sum j u_j x_{k-j}
    (the same for z2 with 2 u); u_{k+2} = (C x_k - 3/2 y2_k) / ((k+1)(k+2)).
    """
    u = np.zeros(n + 1, dtype=LD)
    x, y, x2, y2 = (np.zeros(n + 1, dtype=LD) for _ in range(4))
    ju = np.zeros(n + 1, dtype=LD)
    u[0], u[1] = theta, w
    ju[1] = w
    x[0], y[0], x2[0], y2[0] = np.cos(theta), np.sin(theta), np.cos(2 * theta), np.sin(2 * theta)
    for k in range(n - 1):
        if k > 0:
            a = ju[1:k + 1]
            x[k] = -np.dot(a, y[k - 1::-1]) / k
            y[k] = np.dot(a, x[k - 1::-1]) / k
            x2[k] = -2 * np.dot(a, y2[k - 1::-1]) / k
            y2[k] = 2 * np.dot(a, x2[k - 1::-1]) / k
        u[k + 2] = (c * x[k] - LD(1.5) * y2[k]) / ((k + 1) * (k + 2))
        ju[k + 2] = (k + 2) * u[k + 2]
    return u


def ld_eval(u: np.ndarray, x: np.ndarray | np.longdouble) -> tuple[np.ndarray, np.ndarray]:
    """theta and theta' of the polynomial u at offsets x (long double Horner)."""
    x = np.asarray(x, dtype=LD)
    th = np.full(x.shape, u[-1], dtype=LD)
    dth = np.full(x.shape, (u.size - 1) * u[-1], dtype=LD)
    for k in range(u.size - 2, 0, -1):
        th = th * x + u[k]
        dth = dth * x + k * u[k]
    return th * x + u[0], dth


def reference_run(sim: Simulation, samples: np.ndarray) -> tuple[np.ndarray, list[float]]:
    """theta at ``samples`` (sorted, in the run) and every crossing of the horizontal, long double."""
    th, w = LD(sim.theta_start), LD(sim.theta_prime_start)
    out = np.full(samples.size, np.nan, dtype=LD)
    crossings: list[float] = []
    samples_ld = samples.astype(LD)
    for a, b, day in arc_bounds(sim.psi_start, sim.psi_end, sim.psi1):
        c = LD(sim.c_day if day else sim.c_night)
        n = max(math.ceil((b - a) / REF_STEP_RAD), 1)
        edges = LD(a) + (LD(b) - LD(a)) * np.arange(n + 1, dtype=LD) / n
        for x0, x1 in zip(edges[:-1], edges[1:]):
            u = ld_series(th, w, c, REF_ORDER)
            sel = (samples_ld >= x0) & (samples_ld <= x1) if x1 == edges[-1] else (
                (samples_ld >= x0) & (samples_ld < x1))
            if sel.any():
                out[sel] = ld_eval(u, samples_ld[sel] - x0)[0]
            th1 = ld_eval(u, x1 - x0)[0][()]
            if np.floor((th - PI_LD / 2) / PI_LD) == np.floor((th1 - PI_LD / 2) / PI_LD) and min(
                    abs(np.cos(th)), abs(np.cos(th1))) > 0.3:
                th, w = (v[()] for v in ld_eval(u, x1 - x0))  # a 0.1 rad step this far from the horizontal
                continue
            xs = np.linspace(LD(0), x1 - x0, 33, dtype=LD)
            k = np.floor((ld_eval(u, xs)[0] - PI_LD / 2) / PI_LD)
            for i in np.flatnonzero(np.diff(k)):
                target = PI_LD / 2 + PI_LD * max(k[i], k[i + 1])
                x = (xs[i] + xs[i + 1]) / 2
                for _ in range(30):
                    f, df = ld_eval(u, x)
                    x = x - (f - target) / df
                crossings.append(float(x0 + x))
            th, w = (v[()] for v in ld_eval(u, x1 - x0))
    return out, crossings


@pytest.fixture(scope="module")
def fig4() -> tuple[Simulation, object, np.ndarray, list[float]]:
    sim = Simulation.from_scenario("paper_fig4")
    res = sim.run()
    ref_theta, ref_cross = reference_run(sim, res.psi)
    return sim, res, ref_theta, ref_cross


def test_reference_is_independent_and_sharp():
    """The long double series agrees with the package's series (double) to rounding, and halving its step
    moves the end of a 2-orbit run by less than 1e-17 rad (truncation far below the package's error)."""
    u_ld = ld_series(LD(0.9), LD(0.2), LD(2.4), 20)
    u = np.empty(kernels.ORDER_MAX + 2)
    s = np.empty_like(u)
    co = np.empty_like(u)
    kernels.series(0.9, 0.2, 2.4, 20, u, s, co)
    assert np.max(np.abs(u[:21] - u_ld.astype(float))) < 1e-15
    sim = Simulation.from_scenario("paper_fig4", orbits=2)
    end = np.array([sim.psi_end])
    global REF_STEP_RAD
    a = reference_run(sim, end)[0][0]
    REF_STEP_RAD, keep = REF_STEP_RAD / 2, REF_STEP_RAD
    try:
        b = reference_run(sim, end)[0][0]
    finally:
        REF_STEP_RAD = keep
    assert abs(float(a - b)) < 1e-17


def test_fig4_samples_within_1e_13_of_the_reference(fig4):
    """Every one of the 2,173 samples of the 12-orbit Fig. 4 run (the 2-degree grid) is within 1e-13 rad."""
    sim, res, ref_theta, _ = fig4
    assert res.psi.size == 2173
    assert np.all(np.isfinite(ref_theta))
    err = np.abs(res.theta.astype(LD) - ref_theta)
    assert float(err.max()) <= 1e-13


def test_fig4_crossings_within_1e_12_of_the_reference(fig4):
    """All four crossings (the first at orbit 8.5806, the paper's ninth orbit) within 1e-12 rad."""
    sim, res, _, ref_cross = fig4
    assert len(res.crossings) == len(ref_cross) == 4
    assert res.crossings[0].orbit == pytest.approx(8.5806, abs=1e-4)
    assert max(abs(c.psi_rad - r) for c, r in zip(res.crossings, ref_cross)) <= 1e-12


def test_samples_are_the_schedule_grid_and_steps_are_long(fig4):
    """The samples stay on the schedule (steps_in per arc, arc ends exact) while the steps are adaptive:
    about ten times fewer steps than samples, none longer than STEP_MAX_RAD."""
    sim, res, _, _ = fig4
    grid = [sim.psi_start]
    psi = sim.psi_start
    while psi < sim.psi_end - kernels.SNAP:
        b, n = arc_steps(psi, sim.psi_end, sim.psi1, sim.step_rad)
        h = (b - psi) / n
        grid += [psi + j * h for j in range(1, n)] + [b]
        psi = b
    assert np.array_equal(res.psi, np.array(grid))
    st = np.zeros(8)
    u = np.empty(kernels.ORDER_MAX + 2)
    s, co = np.empty_like(u), np.empty_like(u)
    cbuf = np.empty((3, taylor_adaptive.CROSS_ROOM))
    xs = [np.empty(8) for _ in range(3)]
    steps, lengths = 0, []
    th, w, psi = sim.theta_start, sim.theta_prime_start, sim.psi_start
    while psi < sim.psi_end - kernels.SNAP:
        b = min(next_switch(psi, sim.psi1), sim.psi_end)
        taylor_adaptive.adaptive_begin(st, u, s, co, cbuf, psi, th, w, sim.drag_parameter_at(0.5 * (psi + b)), b,
                                       *xs, 0)
        steps += 1
        lengths.append(st[taylor_adaptive.AD_XE] - st[taylor_adaptive.AD_X])
        while st[taylor_adaptive.AD_XE] < b:
            taylor_adaptive.adaptive_to(st, u, s, co, cbuf, st[taylor_adaptive.AD_XE] + 1e-9, b, *xs, 0)
            steps += 1
            lengths.append(st[taylor_adaptive.AD_XE] - st[taylor_adaptive.AD_X])
        th, w, psi = st[taylor_adaptive.AD_TH1], st[taylor_adaptive.AD_W1], b
    assert th == res.theta[-1]
    assert steps < res.psi.size / 8
    assert max(lengths) <= taylor_adaptive.STEP_MAX_RAD


def test_stepper_reproduces_run_bit_for_bit_with_crossings():
    """The Stepper (the ROS simulator's path) over the 12-orbit run: same samples, crossings and max |theta|,
    to the bit, each crossing reported with the sample interval that holds it."""
    sim = Simulation.from_scenario("paper_fig4")
    r = sim.run()
    st = sim.stepper()
    thetas, found = [st.theta], []
    while not st.done:
        a, b = st.peek()
        got = st.advance(sim.model.step_density(a, b))
        assert all(a < c.psi_rad <= b + 1e-12 for c in got)
        found += got
        thetas.append(st.theta)
    assert np.array_equal(np.array(thetas), r.theta)
    assert [c.psi_rad for c in found] == [c.psi_rad for c in r.crossings]
    assert st.max_abs_theta == r.max_abs_theta


def _batch_sets(k: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Parameter sets as benchmarks/bench_core.py draws them (altitude 140-220 km, C_2 in [0.5, 2.6])."""
    rng = np.random.default_rng(seed)
    r_e = 6378e3
    psi1 = math.pi - np.arcsin(r_e / (r_e + rng.uniform(140.0, 220.0, k) * 1e3))
    c_night = rng.uniform(0.5, 2.6, k)
    c_day = np.minimum(c_night * rng.uniform(1.0, 1.12, k), 2.95)
    return psi1, c_day, c_night


def test_batch_crossing_yes_no_identical_to_the_fixed_step_path():
    """On 400 of the benchmark's parameter sets (12 orbits), the adaptive batch and the fixed 2-degree steps
    (run_fixed) agree on crossing yes/no and the number of crossings for every set, and on the first
    crossing and the final state of the librating sets to 1e-9 rad."""
    psi1, c_day, c_night = _batch_sets(400, 17)
    b = simulate_batch(psi1, c_day, c_night, 12.0, threads=False)
    step = math.radians(2.0)
    dummy = np.empty(1)
    first = np.full(psi1.size, np.nan)
    ncross = np.empty(psi1.size, dtype=int)
    th_end = np.empty(psi1.size)
    for i in range(psi1.size):
        xs = [np.empty(4) for _ in range(3)]
        p0 = -psi1[i]
        _, nx, th, _, _ = kernels.run_fixed(math.asin(c_day[i] / 3.0), 0.0, p0, p0 + 24 * math.pi, psi1[i], c_day[i],
                                            c_night[i], 0.0, step, False, dummy, dummy, dummy, *xs)
        ncross[i], th_end[i] = nx, th
        if nx:
            first[i] = xs[0][0]
    yes = ~np.isnan(first)
    assert 20 < yes.sum() < psi1.size
    assert np.array_equal(np.isnan(b.first_crossing_psi), ~yes)
    assert np.array_equal(b.n_crossings, ncross)
    assert np.max(np.abs(b.first_crossing_psi[yes] - first[yes])) < 1e-9
    assert np.max(np.abs(b.theta_end[~yes] - th_end[~yes])) < 1e-9


def test_crossing_exclusion_is_exact():
    """A step that may_cross excludes never reaches a horizontal anywhere on it (dense check, 2,000 random
    steps near the horizontal), and every step whose polynomial reaches one is scanned and found."""
    rng = np.random.default_rng(4)
    u = np.empty(kernels.ORDER_MAX + 2)
    s, co = np.empty_like(u), np.empty_like(u)
    out = [np.empty(taylor_adaptive.CROSS_ROOM) for _ in range(3)]
    n = taylor_adaptive.ADAPTIVE_ORDER
    excluded = reached = 0
    for _ in range(2000):
        th0 = rng.uniform(0.9, 1.7)
        w0 = rng.uniform(-0.6, 0.6)
        c = rng.uniform(0.5, 2.9)
        kernels.series(th0, w0, c, n, u, s, co)
        h = min(taylor_adaptive.adaptive_h(u, n), taylor_adaptive.STEP_MAX_RAD)
        th1, w1, r = taylor_adaptive.poly_reach(u, n, h)
        dense = np.polyval(u[n::-1], np.linspace(0.0, h, 4001))
        hits = bool(np.any(np.diff(np.floor((dense - math.pi / 2) / math.pi)) != 0))
        if not taylor_adaptive.may_cross(th0, r):
            excluded += 1
            assert not hits
        elif hits:
            reached += 1
            assert taylor_adaptive.scan_crossings(u, n, h, th0, th1, *out) >= 1
    assert excluded > 200 and reached > 50


def test_touch_and_return_inside_one_scan_interval_gives_two_crossings():
    """A step polynomial whose peak passes the horizontal by 1e-6 rad between two scan samples (both ends and
    every sample below it): the turning-point check finds both crossings."""
    n = taylor_adaptive.ADAPTIVE_ORDER
    u = np.zeros(kernels.ORDER_MAX + 2)
    h = 1.0
    x0 = 0.5 + 0.5 / 16  # the middle of a scan interval
    # theta(x) = pi/2 + 1e-6 - (x - x0)^2
    u[0], u[1], u[2] = math.pi / 2 + 1e-6 - x0 * x0, 2 * x0, -1.0
    th0 = kernels.poly(u, n, 0.0)[0]
    th1 = kernels.poly(u, n, h)[0]
    samples = [kernels.poly(u, n, h * i / 16)[0] for i in range(17)]
    assert max(samples) < math.pi / 2
    _, _, r = taylor_adaptive.poly_reach(u, n, h)
    assert taylor_adaptive.may_cross(th0, r)
    out = [np.empty(taylor_adaptive.CROSS_ROOM) for _ in range(3)]
    m = taylor_adaptive.scan_crossings(u, n, h, th0, th1, *out)
    assert m == 2
    assert out[0][0] == pytest.approx(x0 - 1e-3, abs=1e-9) and out[0][1] == pytest.approx(x0 + 1e-3, abs=1e-9)
    assert out[1][0] == out[1][1] == pytest.approx(math.pi / 2)
