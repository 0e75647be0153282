"""Paper quantities (Eqs. 2-10), the numerical example, and the resonance condition both ways."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tether_sim.config.run_config import RunConfig
from tether_sim.config.schema import defaults
from tether_sim.core.density import Nrlmsis, make_model, msis_density
from tether_sim.core.physics import (
    TetherConfig,
    drag_parameter,
    libration_frequency,
    required_ballistic,
    resonance_altitude_km,
    shadow_angles,
    steady_angle,
)
from tether_sim.errors import ParameterError

R_E = 6378e3
H = 160e3
RHO_2 = 1.04e-9


def test_numerical_example_required_ballistic():
    """Paper: 2 sqrt(6) / [rho_2 (R_E + h)^2] = 1.10e-4 at h = 160 km, rho_2 = 1.04e-9 kg/m^3."""
    req = required_ballistic(RHO_2, R_E, H)
    assert req == pytest.approx(2 * math.sqrt(6) / (RHO_2 * (R_E + H) ** 2), rel=1e-14)
    assert round(req, 6) == pytest.approx(1.10e-4, abs=1e-12)  # the paper's three digits
    assert req == pytest.approx(1.1020e-4, rel=1e-4)


def test_numerical_example_tether_ballistic_and_p2():
    """C_D A/(m l) = 2.2 * 1 / (20 * 1000) = 1.10e-4; p_2 within 0.01 of 1 (once per orbit)."""
    cfg = TetherConfig(R_E, H, mu_m3_s2=3.986004418e14, drag_coefficient=2.2, area_m2=1.0, mass_kg=20.0,
                       tether_length_m=1000.0)
    assert cfg.ballistic == pytest.approx(1.10e-4, rel=1e-14)
    c2 = cfg.drag_parameter(RHO_2)
    assert c2 == pytest.approx(0.5 * 1.1e-4 * RHO_2 * (R_E + H) ** 2, rel=1e-14)  # Eq. (2)
    p2 = libration_frequency(c2)
    assert abs(p2 - 1.0) < 0.01
    assert p2 == pytest.approx(1.003624, abs=1e-6)
    # Eq. (10) satisfied to the paper's precision: the two sides agree within 0.2 %
    assert cfg.ballistic / cfg.required_ballistic(RHO_2) == pytest.approx(1.0, abs=2e-3)


def test_eq10_is_eq6_equal_one():
    """With the ballistic of Eq. (10) exactly, C_i = sqrt(6) and p_i = 1 to rounding."""
    req = required_ballistic(RHO_2, R_E, H)
    c = drag_parameter(req, RHO_2, R_E + H)
    assert c == pytest.approx(math.sqrt(6), rel=1e-14)
    assert libration_frequency(c) == pytest.approx(1.0, abs=1e-14)


def test_steady_angle_and_frequency_formulae():
    """Eq. (4) and Eq. (6) on a few values, and the linearisation p^2 = 3 cos^2(theta_0) they imply."""
    for c in (0.0, 0.5, 1.0, 2.44504, 2.9):
        th0 = steady_angle(c)
        assert math.sin(th0) == pytest.approx(c / 3, rel=1e-15, abs=1e-300)
        p = libration_frequency(c)
        assert p * p == pytest.approx(3 * math.cos(th0) ** 2, rel=1e-13)


@pytest.mark.parametrize("n", [2, 3, 10])
def test_higher_orders_have_no_real_solution(n):
    """Eq. (9) only has a real solution for n = 1; n >= 2 raises and says why."""
    with pytest.raises(ParameterError) as info:
        required_ballistic(RHO_2, R_E, H, n=n)
    msg = str(info.value)
    assert info.value.field == "order"
    assert f"n = {n}" in msg and "only n = 1" in msg and "\n" not in msg


def test_order_zero_is_rejected():
    with pytest.raises(ParameterError, match="order"):
        required_ballistic(RHO_2, R_E, H, n=0)


def test_shadow_angles_geometry():
    """beta = asin(R_E/R), Psi1 = pi - beta, Psi2 = 2 beta; the two arcs make one orbit."""
    psi1, psi2 = shadow_angles(R_E, R_E + H)
    beta = math.asin(R_E / (R_E + H))
    assert psi1 == pytest.approx(math.pi - beta, abs=1e-15)
    assert psi2 == pytest.approx(2 * beta, abs=1e-15)
    assert 2 * psi1 + psi2 == pytest.approx(2 * math.pi, abs=1e-14)
    assert math.degrees(psi1) == pytest.approx(102.70, abs=0.01)
    # vectorised, as the batch uses it
    p1, p2 = shadow_angles(R_E, R_E + np.array([100e3, 400e3]))
    assert np.all(np.diff(p1) > 0) and np.allclose(2 * p1 + p2, 2 * math.pi)


def _exponential(h0_km: float, rho0: float, scale_km: float):
    return lambda h_km: rho0 * math.exp(-(h_km - h0_km) / scale_km)


@pytest.mark.parametrize("h_km", [120.0, 160.0, 250.0, 600.0])
def test_resonance_altitude_round_trip(h_km):
    """resonance_altitude_km inverts required_ballistic under the same density law to 1e-6 km."""
    rho_at = _exponential(160.0, RHO_2, 22.0)
    ballistic = required_ballistic(rho_at(h_km), R_E, h_km * 1e3)
    h = resonance_altitude_km(ballistic, rho_at, R_E)
    assert h == pytest.approx(h_km, abs=1e-6)


def test_resonance_altitude_none_outside_range():
    rho_at = _exponential(160.0, RHO_2, 22.0)
    # a larger C_D A/(m l) resonates where the air is thinner, i.e. higher up (22 km per factor e)
    assert resonance_altitude_km(1e20, rho_at, R_E) is None  # would need h ~ 1370 km
    assert resonance_altitude_km(1e-10, rho_at, R_E) is None  # would need h ~ -140 km


def test_check_density_no_steady_state_message():
    """C_i >= 3 is refused with the physical reason and the largest allowed density."""
    cfg = TetherConfig.from_params(RunConfig.from_mapping({}))  # the schema's defaults: the paper's example
    rho_max = 3.0 / cfg.drag_parameter(1.0)
    assert cfg.check_density(0.999 * rho_max, "rho_day_kg_m3") == pytest.approx(2.997, rel=1e-12)
    with pytest.raises(ParameterError) as info:
        cfg.check_density(rho_max * 1.001, "rho_day_kg_m3")
    msg = str(info.value)
    assert msg.startswith("rho_day_kg_m3:") and "no steady libration angle" in msg and "\n" not in msg


# --- NRLMSIS 2.1 through pymsis, with every index passed explicitly ---------------------------------------


def test_msis_day_denser_than_night_at_160_km():
    """At 160 km, subsolar density > antisolar density, both of the paper's ~1e-9 kg/m^3 order."""
    args = (160.0, "2000-03-20T12:00:00", 150.0, 150.0, 4.0)
    day = float(msis_density(*args, night=False)[0])
    night = float(msis_density(*args, night=True)[0])
    assert day > night
    assert 3e-10 < night < day < 5e-9
    assert 1.0 < day / night < 2.0
    # pinned pymsis 2.1 values (measured): the night value is within 4 % of the paper's rho_2 = 1.04e-9
    assert day == pytest.approx(1.1526e-9, rel=1e-3)
    assert night == pytest.approx(1.0060e-9, rel=1e-3)


def test_msis_deterministic_and_offline(monkeypatch):
    """Explicit F10.7/F10.7a/Ap: identical values on repeated calls, and no network is touched.

    Any attempt to open a socket (pymsis would need one to download space-weather indices)
    fails the test.
    """
    import socket

    def no_network(*_a, **_k):
        raise AssertionError("NRLMSIS model tried to use the network")

    monkeypatch.setattr(socket, "socket", no_network)
    monkeypatch.setattr(socket, "create_connection", no_network)
    p = defaults()
    p.update(density_model="nrlmsis", altitude_km=160.0, f107_sfu=120.0, f107a_sfu=130.0, ap=7.0)
    m1 = make_model(RunConfig.from_mapping(p))
    m2 = make_model(RunConfig.from_mapping(p))
    assert isinstance(m1, Nrlmsis)
    assert (m1.rho_day, m1.rho_night) == (m2.rho_day, m2.rho_night)
    assert m1.rho_day > m1.rho_night > 0


def test_msis_responds_to_solar_flux():
    """The explicit F10.7 is really used: higher solar flux, denser thermosphere at 160 km."""
    lo = float(msis_density(160.0, "2000-03-20T12:00:00", 70.0, 70.0, 4.0, night=False)[0])
    hi = float(msis_density(160.0, "2000-03-20T12:00:00", 250.0, 250.0, 4.0, night=False)[0])
    assert hi > 1.2 * lo


def test_density_module_does_not_load_numba():
    """The density node imports tether_sim.core.density: it must not pay for numba (day_weight is pure Python)."""
    import subprocess
    import sys

    code = ("import sys; from tether_sim.config.run_config import RunConfig; import tether_sim.core.density as d; "
            "d.make_model(RunConfig.from_mapping({})); print('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"


def test_simulation_docstring_example_is_a_real_doctest():
    """The module example prints the paper_fig4 crossing orbit 8.5806 (it said 8.4)."""
    import doctest

    import tether_sim.core.simulation as sim_mod

    res = doctest.testmod(sim_mod)
    assert res.attempted >= 3 and res.failed == 0
