"""The reel actuator (R1) of core/reel.py, against scipy's solve_ivp of its differential equation."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.core.reel import ReelActuator
from tether_sim.core.simulation import Simulation


@pytest.mark.parametrize("tau,amax,u0,cmd,dt", [(2.0, 0.0, 0.0, 0.2, 29.0), (2.0, 0.05, -0.1, 0.2, 29.0),
                                                 (0.0, 0.05, 0.0, -0.2, 3.0), (5.0, 0.01, 0.1, -0.2, 8.0)])
def test_mean_and_end_rate_match_the_ode(tau, amax, u0, cmd, dt):
    def f(_t, y):
        d = (cmd - y[0]) / tau if tau > 0 else np.sign(cmd - y[0]) * 1e9
        if amax > 0:
            d = np.clip(d, -amax, amax)
        return [d, y[0]]

    sol = solve_ivp(f, (0.0, dt), [u0, 0.0], rtol=1e-11, atol=1e-13, max_step=0.01)
    reel = ReelActuator(tau, 0.0, amax)
    reel.reset(u0)
    mean = reel.apply(cmd, dt)
    assert abs(mean - sol.y[1, -1] / dt) < 1e-6
    assert abs(reel.rate_m_s - sol.y[0, -1]) < 1e-6


def test_rate_limit_and_passthrough():
    reel = ReelActuator(0.0, 0.25, 0.0)
    assert reel.apply(0.4, 10.0) == 0.25
    free = ReelActuator()
    assert free.passthrough and free.apply(0.123456789, 10.0) == 0.123456789


def test_default_reel_keeps_the_closed_loop_and_a_lag_changes_it():
    def run(**kw):
        p = load_scenario("paper_fig4", {"controller": "robust", "orbits": 0.5, **kw})
        sim = Simulation(p)
        return sim.run(controller=make_controller("robust", sim.params))

    a, b, c = run(), run(reel_lag_s=0.0), run(reel_lag_s=20.0, reel_max_accel_m_s2=0.01)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.length_m, b.length_m)
    assert not np.array_equal(a.length_m, c.length_m)
    # the lagging reel's step rates change by at most a_max * dt per step
    dt = np.diff(c.time_s)
    assert np.all(np.abs(np.diff(c.length_rate_m_s)) <= 0.01 * dt * (1 + 1e-9) + 1e-12)
