"""The sensor model (S1)/(S2) of control/sensor.py and the closed loop behind it (control/sensing.py).

Independent checks: the noise statistics against the parameters (sample mean and standard deviation over
4000 samples, 4-sigma tolerances), the quantisation against the quantum, the Hermite interpolant against a
cubic it must reproduce exactly, and the sample times and latency against their definitions.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from tether_sim.config.scenario import load_scenario
from tether_sim.control import make_controller
from tether_sim.control.metrics import closed_loop_metrics
from tether_sim.control.sensing import SensedLaw
from tether_sim.control.sensor import SampleStream, SensorModel, hermite
from tether_sim.core.simulation import Simulation


def _stream(seed: int = 3, **kw: float) -> list:
    sensor = SensorModel(seed=seed, **kw)
    out = []
    for i in range(4000):
        out.append(sensor.measure(float(i), 0.3, -0.1, 1000.0))
    return out


def test_noise_bias_and_quantum_follow_the_parameters():
    sigma, bias, q = math.radians(0.1), math.radians(0.05), math.radians(0.01)
    ms = _stream(angle_sigma_rad=sigma, angle_bias_rad=bias, angle_quantum_rad=q)
    th = np.array([m.theta_rad for m in ms])
    n = th.size
    assert abs(th.mean() - (0.3 + bias)) < 4 * sigma / math.sqrt(n)
    assert abs(th.std() / sigma - 1.0) < 4 / math.sqrt(2 * n) + 0.01  # + quantum^2/12 relative ~0.4 %
    assert np.allclose(th / q, np.round(th / q), atol=1e-6)
    lm = np.array([m.length_m for m in ms])
    assert np.allclose(lm / 0.001, np.round(lm / 0.001), atol=1e-6)
    # the encoder rate is the difference of successive lengths (S2)
    assert np.allclose([m.length_rate_m_s for m in ms[1:]], np.diff(lm) * 1.0)


def test_seeded_runs_repeat_and_seeds_differ():
    a, b, c = _stream(seed=5), _stream(seed=5), _stream(seed=6)
    assert [m.theta_rad for m in a] == [m.theta_rad for m in b]
    assert [m.theta_rad for m in a] != [m.theta_rad for m in c]


def test_hermite_reproduces_a_cubic():
    def y(t: float) -> float:
        return 0.3 * t**3 - t**2 + 2.0 * t - 1.0

    def v(t: float) -> float:
        return 0.9 * t**2 - 2.0 * t + 2.0

    for t in np.linspace(1.0, 3.0, 7):
        assert abs(hermite(t, 1.0, 3.0, y(1.0), v(1.0), y(3.0), v(3.0)) - y(t)) < 1e-12


def test_samples_at_the_rate_released_after_the_latency():
    s = SampleStream(SensorModel(rate_hz=2.0, latency_s=0.75, seed=1))
    s.advance(0.0, 0.1, 0.0, 0.0, 0.0, 1000.0)
    s.advance(10.0, 0.1, 0.0, 0.0, 0.0, 1000.0)
    assert s.taken == 21  # t = 0, 0.5, ..., 10
    got = s.ready(5.0)
    assert [m.stamp_s for m in got] == [0.5 * i for i in range(9)]  # stamp + 0.75 <= 5
    assert s.ready(5.0) == []  # each sample once
    assert [m.stamp_s for m in s.ready(100.0)][0] == 4.5


def test_realistic_closed_loop_is_seeded_and_sees_only_estimates():
    def run(seed: int):
        p = load_scenario("paper_fig4", {"controller": "robust", "orbits": 1.0, "sensing": "realistic", "seed": seed})
        sim = Simulation(p)
        law = make_controller("robust", sim.params)
        assert isinstance(law, SensedLaw)
        res = sim.run(controller=law)
        return res, law

    r1, l1 = run(4)
    r2, _ = run(4)
    r3, _ = run(5)
    assert np.array_equal(r1.theta, r2.theta) and np.array_equal(r1.length_m, r2.length_m)
    assert not np.array_equal(r1.length_m, r3.length_m)
    # the law's own record of the last state is the estimate, not the truth
    prev = l1.law.estimator.prev
    assert prev is not None and prev[1] != r1.theta[-2]
    e = l1.errors()
    # the bias (0.05 deg) dominates the angle error; the rate from ~4000 samples of 0.1 deg noise
    assert 0.03 < e["theta_rms_deg"] < 0.2 and e["theta_rate_rms_rad_s"] < 2e-5
    assert closed_loop_metrics(r1)["crossings"] == 0


@pytest.mark.slow  # heavy for `make test-fast`'s inner loop; `make test` runs it
def test_simulate_json_reports_the_estimator():
    out = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "simulate", "--controller", "robust",
                          "--sensing", "realistic", "--seed", "2", "--orbits", "0.5", "--reel-lag-s", "2",
                          "--design-drag-coefficient", "2.4", "--json"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    c = json.loads(out.stdout)["controller"]
    assert c["sensing"] == "realistic" and c["estimator"]["theta_rms_deg"] > 0 and "pp_deg" in c
    bad = subprocess.run([sys.executable, "-m", "tether_sim.cli.main", "simulate", "--sensing", "exact"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "sensing" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_a_block_of_samples_equals_the_samples_one_by_one():
    # the stream draws the noise of a step's samples at once: the same numbers as one draw per sample
    one, block = SensorModel(seed=9), SensorModel(seed=9)
    stamps = np.arange(12.0)
    theta, phi, length = 0.3 + 0.01 * stamps, -0.1 + 0.0 * stamps, 1000.0 + 0.2 * stamps
    singles = [one.measure(float(t), float(a), float(b), float(c)) for t, a, b, c in zip(stamps, theta, phi, length)]
    rows = np.vstack([block.measure_block(stamps[:5], theta[:5], phi[:5], length[:5]),
                      block.measure_block(stamps[5:], theta[5:], phi[5:], length[5:])])
    assert [tuple(r) for r in rows] == [(m.stamp_s, m.theta_rad, m.phi_rad, m.length_m, m.length_rate_m_s)
                                        for m in singles]
