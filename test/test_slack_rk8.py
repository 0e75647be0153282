"""A dip of the tension below 0 and back between two samples is the slack event on the extended model's RK8 steps
(core/integrators/extended.py: the search between event samples) and on the rigid tether's Taylor steps
(core/integrators/rigid_tension.py), at coarse and fine samples, against scipy's DOP853 on the same equations.

Each case is a grazing swing (the tether passing the horizontal at theta' near -2, where T = l ((1 + theta')^2 - 1)
nearly vanishes): its initial rate is tuned so that T dips to -1e-5 l (about -0.3 uN per m of tether over
m omega^2 = 27 uN/m) for about 2 mrad of Psi, less than the RK8 event samples' spacing at 10-deg steps."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from test_slack_taylor_tension import assert_the_slack_event

from tether_sim.core.integrators import brent, rigid_tether_taylor
from tether_sim.core.integrators import extended as dynamics
from tether_sim.core.simulation import Simulation

OMEGA = Simulation.from_scenario("paper_fig4").config.omega_rad_s
# (initial theta' / omega, overrides, the kernel expected: None for the RK8 steps); the smooth blend's densities
# are the steps' midpoint values, so its swing depends on the steps: a rate for each (by step_deg)
CASES: dict[str, tuple[float | dict[float, float], dict[str, Any], Any]] = {
    "rk8_only": (-1.9693268946108544, {"initial_phi_deg": 1e-12}, None),
    "smooth_blend": ({10.0: -1.9600687635226315, 1.0: -1.9594963468438116},
                     {"initial_phi_deg": 1e-12, "density_model": "smooth", "transition_width_deg": 40.0}, None),
    "inclined_wind": (-1.9547051590691789, {"initial_phi_deg": 1e-12, "corotating_atmosphere": True,
                                            "orbit_model": "inclined"}, None),
    "tether_mass": (-1.968176712602949, {"tether_linear_density_kg_m": 1e-4}, rigid_tether_taylor),
    "tether_drag": (-2.0019682669513217, {"tether_diameter_m": 1e-4}, rigid_tether_taylor),
}


def _swing(name: str, step_deg: float) -> Simulation:
    w0, over, kernel = CASES[name]
    w = w0[step_deg] if isinstance(w0, dict) else w0
    sim = Simulation.from_scenario("paper_fig4", orbits=0.2, step_deg=step_deg, initial_theta_deg=0.0,
                                   initial_theta_rate_rad_s=w * OMEGA, **over)
    if name == "rk8_only":
        sim.extended_taylor = False  # the RK8 steps on a run the Taylor steps cover
    assert sim.extended and sim.extended_taylor == (kernel is not None) and (
        kernel is None or sim.taylor_kernel is kernel)
    return sim


def _reference(sim: Simulation) -> tuple[float, float]:
    """(Psi of the first zero of T, min of T) by scipy's DOP853 (rtol 1e-13) over the run's schedule (each step
    with its parameter row): T scanned on the dense output at 40 points per step of DOP853, the zero polished by
    brentq where each trial is a fresh solve_ivp from the start of the DOP853 step holding it."""
    pa, pb, qs, y0 = sim.extended_schedule()
    y, low = y0.copy(), math.inf
    for a, b, q in zip(pa, pb, qs):
        def f(x: float, s: np.ndarray, a: float = a, q: np.ndarray = q) -> np.ndarray:
            out = np.empty(dynamics.NSTATE)
            dynamics.rhs(x - a, s, q, out)
            return out

        sol = solve_ivp(f, (a, b), y, method="DOP853", rtol=1e-13, atol=1e-12, dense_output=True)
        for i, (x0, x1) in enumerate(zip(sol.t[:-1], sol.t[1:])):
            xs = np.linspace(x0, x1, 41)
            g = np.array([dynamics.tension_scaled(x - a, sol.sol(x), q) for x in xs])
            low = min(low, float(g.min()))
            if (g <= 0.0).any():
                j = int(np.argmax(g <= 0.0))

                def tension(x: float, a: float = a, q: np.ndarray = q, x0: float = x0, i: int = i,
                            f: Any = f, sol: Any = sol) -> float:
                    if x == x0:
                        return float(dynamics.tension_scaled(x0 - a, sol.y[:, i], q))
                    end = solve_ivp(f, (x0, x), sol.y[:, i], method="DOP853", rtol=1e-13, atol=1e-12).y[:, -1]
                    return float(dynamics.tension_scaled(x - a, end, q))

                return brentq(tension, xs[j - 1], xs[j], xtol=1e-15, rtol=1e-15), low
        y = sol.y[:, -1]
    raise AssertionError("the reference stays taut")


@pytest.mark.parametrize("step_deg", [10.0, 1.0])
@pytest.mark.parametrize("name", list(CASES))
def test_the_dip_is_the_slack_event_at_coarse_and_fine_samples(name: str, step_deg: float) -> None:
    sim = _swing(name, step_deg)
    want, low = _reference(sim)
    length = sim.length_start_m
    assert -2e-5 * length < low < 0.0  # a shallow dip: T comes back (the reference's scan passes through it)
    assert_the_slack_event(sim, want)


def test_brent_locates_a_minimum_by_reverse_communication() -> None:
    """brent's trials on (x - 0.3)^2 + 0.1 x^4 on [0, 1] converge to the minimum of scipy's minimize_scalar."""
    from scipy.optimize import minimize_scalar

    def f(x: float) -> float:
        return (x - 0.3) ** 2 + 0.1 * x ** 4

    st = np.empty(brent.NBRENT)
    u = brent.begin(st, 0.0, 1.0, 1e-9)
    brent.first(st, f(u))
    trials = 1
    while (u := brent.propose(st)) == u:
        brent.update(st, u, f(u))
        trials += 1
    want = minimize_scalar(f, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-12}).x
    assert st[brent.X] == pytest.approx(want, abs=1e-8) and trials < 30


@pytest.mark.parametrize("name", ["rk8_only", "tether_mass", "tether_drag"])
def test_the_taylor_kernels_slack_in_step_gives_the_zero_of_its_schedule_step(name: str) -> None:
    """The hand-over of a step the RK8 steps took from the Taylor steps: each kernel's slack_in_step from the
    state at the start of the schedule step holding the dip gives its zero (and -1 on the step before it)."""
    sim = _swing(name, 10.0)
    kern = sim.taylor_kernel
    assert kern is not None
    want, _ = _reference(sim)
    r = sim.run()
    pa, pb, qs, _ = sim.extended_schedule()
    k = int(np.searchsorted(pb, want))
    out = np.empty(dynamics.NSTATE)
    for i, taut in ((k - 1, True), (k, False)):
        y = np.array([r.theta[i], r.theta_prime[i], r.phi[i], r.phi_prime[i], r.length_m[i]])
        z = kern.slack_in_step(y, pb[i] - pa[i], qs[i], out)
        if taut:
            assert z == -1.0
        else:
            assert pa[i] + z == pytest.approx(want, abs=1e-10)
            assert abs(dynamics.tension_scaled(z, out, qs[i])) < 1e-12 * out[4]  # the zero (to the series' rounding)
