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
from tether_sim.control.adaptive import AdaptiveLaw, band_scale
from tether_sim.control.metrics import closed_loop_metrics
from tether_sim.control.robust import RobustLaw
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
