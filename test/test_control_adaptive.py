"""The adaptive law (control/adaptive.py): the band scale (A1), the robust law itself while the measured
densities lie in the band, and a mismatched design model that the robust law cannot hold and (A1) does.

The closed loops run on the library's own integrator (core's RK8 step), the law behind the sensor model and the
EKF where the case says ``sensing: realistic``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.control.adaptive import FINE_SOLVES, FINE_TOL, GUARD_TOL, AdaptiveLaw, band_scale
from tether_sim.control.metrics import closed_loop_metrics
from tether_sim.control.periodic import PeriodicOrbit
from tether_sim.control.robust import SCHEDULE_TOL, RobustLaw
from tether_sim.core.simulation import Simulation

LO, HI = 0.8e-9, 1.25e-9

# A grid case of benchmarks/control_realistic.py (17 x 17, seed 20, case 4) the robust law misses: the plant
# at 0.585e-9 by day and 0.668e-9 by night, the design model's C_D 2.026 and m 18.29 kg (the plant's 2.2 and
# 20 kg), so the law sees 0.58 to 0.66e-9, below its band.
THIN = {"rho_day_kg_m3": 5.852e-10, "rho_night_kg_m3": 6.675e-10, "design_drag_coefficient": 2.0256,
        "design_mass_kg": 18.2934, "seed": 4}


@pytest.mark.parametrize("obs, scale", [
    ([], 1.0),
    ([0.9e-9, 1.1e-9], 1.0),                     # inside the band: the design band itself
    ([0.6e-9, 0.7e-9], 0.75),                    # thinner: the band's bottom moves to the thinnest
    ([1.2e-9, 1.5e-9], 1.2),                     # denser: the band's top moves to the densest
    ([0.5e-9, 1.0e-9], math.sqrt(0.8 * 0.625)),  # wider than the band: centred on the spread
])
def test_band_scale_is_the_least_shift_that_fits(obs, scale):
    s = band_scale(obs, LO, HI)
    assert s == pytest.approx(scale, rel=1e-12)
    if obs and max(obs) / min(obs) <= HI / LO:
        assert s * LO <= min(obs) * (1 + 1e-12) and max(obs) <= s * HI * (1 + 1e-12)


def test_rescale_moves_the_reference_length_and_the_guard_and_back():
    p = Simulation(load_scenario("paper_fig4", {"controller": "adaptive"})).params
    law, rob = AdaptiveLaw(p), RobustLaw(p)
    assert (law.l_ref, law.rho_nominal, law.limits) == (rob.l_ref, rob.rho_nominal, rob.limits)
    law.rescale(0.7)
    assert law.l_ref == pytest.approx(0.7 * rob.l_ref, rel=1e-12)
    assert law.limits.rho_guard_kg_m3 == pytest.approx(0.7 * HI, rel=1e-12)
    assert law.theta_r == rob.theta_r  # the band's ratio, so the synthesis, is unchanged
    law.reset()
    assert (law.scale, law.l_ref, law.limits) == (1.0, rob.l_ref, rob.limits)


def test_inside_the_band_the_adaptive_law_is_the_robust_law():
    runs = []
    for name in ("robust", "adaptive"):
        sim = Simulation(load_scenario("paper_fig4", {"controller": name, "orbits": 3.0}))
        law = make_controller(name, sim.params)
        runs.append(sim.run(controller=law))
        if name == "adaptive":
            assert law.scale == 1.0
    assert np.array_equal(runs[0].theta, runs[1].theta)
    assert np.array_equal(runs[0].length_m, runs[1].length_m)


def _paper_law() -> AdaptiveLaw:
    return AdaptiveLaw(Simulation(load_scenario("paper_fig4", {"controller": "adaptive"})).params)


def test_the_schedule_densities_are_the_average_of_the_completed_arcs_that_agree():
    law = _paper_law()
    law.rho_arc = {True: 1.0e-9, False: 1.3e-9}
    assert law.schedule_densities(True) == (1.0e-9, 1.3e-9)  # no completed arc yet: the robust law's
    for rho in (1.000e-9, 1.004e-9, 0.999e-9):  # three day arcs within ARC_AGREE
        law.rho_arc[True] = rho
        law._arc_completed(True)
    day, night = law.schedule_densities(False)
    assert day == pytest.approx(1.001e-9, rel=1e-12) and night == 1.3e-9
    # the arc in progress opens within ARC_AGREE of the average: the average stays
    law.rho_open, law._arc_estimates = {True: 1.006e-9}, [1.006e-9]
    assert law.schedule_densities(True)[0] == pytest.approx(1.001e-9, rel=1e-12)
    # it opens 2 % off: the density moved, the robust law's opening estimate is planned for
    law.rho_open, law._arc_estimates = {True: 1.021e-9}, [1.021e-9]
    assert law.schedule_densities(True)[0] == 1.021e-9
    # an arc 3 % off starts the average again
    law.rho_arc[True] = 1.031e-9
    law._arc_completed(True)
    law._arc_estimates = []
    assert law.schedule_densities(True)[0] == 1.031e-9
    assert law.schedule_tol() == FINE_TOL
    law.schedule_solves = FINE_SOLVES
    assert law.schedule_tol() == SCHEDULE_TOL


def test_the_guard_holds_at_the_tracked_schedules_densities():
    law, rob = _paper_law(), RobustLaw(Simulation(load_scenario("paper_fig4", {"controller": "robust"})).params)
    n = 180
    law.schedule = PeriodicOrbit(np.zeros((n + 1, 3)), np.zeros(n), np.full(n, 2 * math.pi / n), 90,
                                 (1.0e-9, 1.3e-9), 1)
    for latest in (1.295e-9, 1.305e-9, 1.3e-9 * (1 + GUARD_TOL) * 1.001):
        law.rho_hat = rob.rho_hat = {True: 1.0e-9, False: latest}
        assert rob.rho_guard() == latest  # the robust law's: the densest latest estimate
        law._tracking = False
        assert law.rho_guard() == latest
        law._tracking = True  # (A4): the schedule's night density until the estimate is GUARD_TOL above it
        expect = 1.3e-9 if latest <= 1.3e-9 * (1 + GUARD_TOL) else latest / (1 + GUARD_TOL)
        assert law.rho_guard() == pytest.approx(expect, rel=1e-12)
        assert law.rho_guard() >= law.limits.rho_guard_kg_m3


@pytest.mark.slow  # two 8-orbit realistic runs: ~2 s unloaded, ~10 s at load 8
def test_a_thin_mismatched_plant_misses_with_robust_and_is_held_by_adaptive():
    real = {k: v for k, v in load_scenario("realistic").items() if k.startswith(("sensor_", "reel_", "sensing"))}
    out = {}
    for name in ("robust", "adaptive"):
        sim = Simulation(load_scenario("paper_fig4", {**real, **THIN, "controller": name, "orbits": 8.0}))
        law = make_controller(name, sim.params)
        out[name] = closed_loop_metrics(sim.run(controller=law)), law
    (rob, _), (ada, law) = out["robust"], out["adaptive"]
    assert rob["pp_deg"] > 5.0  # the band's C_i guard holds the tether too long for this air
    assert ada["pp_deg"] < 1.0 and ada["crossings"] == 0 and ada["peak_rate_m_s"] <= 0.2 + 1e-12
    assert law.scale == pytest.approx(5.8e-10 / LO, rel=0.03)  # the band's bottom at the thinnest seen
    assert law.errors()["theta_rms_deg"] < 0.06
