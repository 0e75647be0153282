"""The EKF of (E1) (control/estimator.py) on a true trajectory of the library's integrator.

Independent of the filter: the truth is the core's run of Eq. (1) (Taylor steps), the drag parameter it
must find is Eq. (2) of the plant.
"""

from __future__ import annotations

import math

import numpy as np

from tether_sim.config.scenario import load_scenario
from tether_sim.control.estimator import LibrationEKF
from tether_sim.control.sensor import SampleStream, SensorModel
from tether_sim.core.simulation import Simulation


def test_ekf_tracks_rate_and_drag_parameter_of_a_free_run():
    p = load_scenario("paper_fig4", {"orbits": 1.0})
    sim = Simulation(p)
    res = sim.run()
    om = sim.config.omega_rad_s
    sigma = math.radians(0.1)
    stream = SampleStream(SensorModel(rate_hz=1.0, latency_s=0.5, angle_sigma_rad=sigma, angle_bias_rad=0.0,
                                      seed=7))
    l0 = sim.length_start_m
    ekf = LibrationEKF(om, sim.psi_start, l0, 1.0, sigma, math.radians(0.01), [float(s) for s in sim.switches()])
    err_w, err_k = [], []
    for psi, th, w in zip(res.psi, res.theta, res.theta_prime):
        t = (psi - sim.psi_start) / om
        stream.advance(t, th, w * om, 0.0, 0.0, l0)
        for m in stream.ready(t):
            ekf.update(m)
        est = ekf.estimate(psi)
        if est is None or t < 600.0:  # 10 minutes to converge from the nominal kappa
            continue
        err_w.append(est[1] - w)
        assert ekf.x is not None
        c_true = sim.config.drag_parameter_at_length(sim.model.density(psi), l0)
        err_k.append(float(ekf.x[2]) / c_true - 1.0)
    rms_w = math.sqrt(np.mean(np.square(err_w)))
    # theta' ~ 0.3 in amplitude; from 0.1 deg samples at 1 Hz the filter holds it to ~1e-3
    assert rms_w < 3e-3, rms_w
    # the drag parameter (the density) within a few percent once settled, away from the switches
    assert np.median(np.abs(err_k)) < 0.03, np.median(np.abs(err_k))
