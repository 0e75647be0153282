"""The real tether: drag at the subsatellite's altitude, tether mass and drag in the rigid model (core/tether.py,
the extended integrator), the beads model (core/beads.py) and their schema options."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import quad
from test_cli import Run, cli

from tether_sim.core import beads
from tether_sim.core import tether as tt
from tether_sim.core.integrators import extended as dyn
from tether_sim.core.simulation import Simulation

PY = sys.executable


def test_moment_matches_quadrature() -> None:
    for x in (0.0, 1e-3, 0.3, 0.4999, 0.5, 0.7, 3.0, -2.0):
        for k in (0, 1, 2):
            ref = quad(lambda u, k=k, x=x: u ** k * math.exp(x * u), 0.0, 1.0, epsabs=0.0, epsrel=1e-13)[0]
            assert tt.moment(k, x) == pytest.approx(ref, rel=1e-14, abs=0.0)


def test_generalised_equations_reduce_to_the_paper() -> None:
    c, th = tt.resonant_drag_parameter()
    assert c == pytest.approx(math.sqrt(6.0), rel=1e-14)  # Eq. (10)
    assert th == pytest.approx(math.asin(math.sqrt(2.0 / 3.0)), rel=1e-13)
    assert tt.steady_angle(1.5) == pytest.approx(math.asin(0.5), rel=1e-14)  # Eq. (4)
    assert tt.libration_frequency(1.5) == pytest.approx(math.sqrt(3.0 - 1.5 ** 2 / 3.0), rel=1e-13)  # Eq. (6)


def test_generalised_resonance_is_one_libration_per_orbit() -> None:
    """(10') with tether drag, mass and altitude: p of (6') is 1, and (6') is the numerical slope of (1')."""
    c_t, k_i, a = 0.4, 1.02, 0.045
    c, th0 = tt.resonant_drag_parameter(c_t, k_i, a)
    assert tt.steady_angle(c, c_t, k_i, a) == pytest.approx(th0, abs=1e-12)
    assert tt.libration_frequency(c, c_t, k_i, a) == pytest.approx(1.0, abs=1e-9)

    def f(t: float) -> float:  # the right-hand side of (1')
        return math.cos(t) * (tt.drag_torque(t, c, c_t, k_i, a) - 3.0 * math.sin(t))
    h = 1e-6
    assert -(f(th0 + h) - f(th0 - h)) / (2 * h) == pytest.approx(1.0, abs=1e-7)
    assert c < math.sqrt(6.0)  # the tether's own drag takes part of the resonant torque


def _rhs(y: np.ndarray, q: np.ndarray) -> np.ndarray:
    out = np.empty(dyn.NSTATE)
    dyn.rhs(0.0, y, q, out)
    return out


@pytest.mark.parametrize("kappa", [0.0, 1.0 / 22e3, 1.0 / 300.0])
def test_tether_drag_against_quadrature(kappa: float) -> None:
    """Q_theta, Q_phi of the distributed load 1/2 rho(h(s)) C_Dt d |v_n| v_n against scipy's quad, 1e-10."""
    theta, phi, ln = 1.0, 0.3, 1000.0
    wy, wz_amp, u_off = 0.93, 0.06, 0.4
    dt = 0.8
    y = np.array([theta, 0.0, phi, 0.0, ln])
    base = _rhs(y, dyn.make_q(0.0, 0.0, 0.0, wy, wz_amp, u_off, 0.0, kappa, 0.0, 1e-12))
    got = _rhs(y, dyn.make_q(0.0, 0.0, 0.0, wy, wz_amp, u_off, 0.0, kappa, dt, 1e-12)) - base
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    w = np.array([0.0, wy, wz_amp * math.cos(u_off)])
    rhat = np.array([-cp * ct, -cp * st, sp])
    d_th = np.array([cp * st, -cp * ct, 0.0])
    d_ph = np.array([sp * ct, sp * st, cp])
    wn = w - (w @ rhat) * rhat

    def load(s: float) -> np.ndarray:  # force per length / (m omega^2) at s, density at the element's altitude
        return -dt * math.exp(kappa * s * cp * ct) * np.linalg.norm(wn) * wn

    q_th = quad(lambda s: load(s) @ (s * d_th), 0.0, ln, epsabs=0.0, epsrel=1e-13)[0]
    q_ph = quad(lambda s: load(s) @ (s * d_ph), 0.0, ln, epsabs=0.0, epsrel=1e-13)[0]
    k_i = 1.0 + 1e-12 * ln / 3.0
    assert got[1] == pytest.approx(q_th / (ln * ln * cp * cp * k_i), rel=1e-10)
    assert got[3] == pytest.approx(q_ph / (ln * ln * k_i), rel=1e-10)


def test_tether_mass_scales_drag_torque_only() -> None:
    """A massive tether keeps the gravity-gradient libration (its own torque scales with the inertia)."""
    y = np.array([0.7, 0.1, 0.0, 0.0, 1000.0])
    q0 = dyn.make_q(0.0, 0.0, 0.0)
    qm = dyn.make_q(0.0, 0.0, 0.0, mu=0.05)
    assert _rhs(y, qm)[1] == pytest.approx(_rhs(y, q0)[1], rel=1e-14)
    qd0 = dyn.make_q(0.0, 0.0, 5.0)
    qdm = dyn.make_q(0.0, 0.0, 5.0, mu=0.05)
    k_i = 1.0 + 0.05 * 1000.0 / 3.0
    drag0 = _rhs(y, qd0)[1] - _rhs(y, q0)[1]
    assert _rhs(y, qdm)[1] - _rhs(y, qm)[1] == pytest.approx(drag0 / k_i, rel=1e-12)


def test_defaults_keep_the_paper_and_drag_altitude_moves_the_crossing() -> None:
    paper = Simulation.from_scenario("paper_fig4", orbits=10.0)
    assert not paper.extended
    sub = Simulation.from_scenario("paper_fig4", orbits=10.0, drag_altitude="subsatellite")
    assert sub.extended
    # the subsatellite 1 km down at theta_0 ~ 61 deg sees exp(485 m / 22 km) ~ 2.2 % more air
    assert sub.theta_start > paper.theta_start
    fc_p, fc_s = paper.run().first_crossing, sub.run().first_crossing
    assert fc_p is not None and fc_s is not None and fc_s.orbit < fc_p.orbit


def test_inverse_scale_height_of_nrlmsis_is_its_own() -> None:
    from tether_sim.core.density import inverse_scale_height, msis_density

    sim = Simulation.from_scenario("paper_fig4", density_model="nrlmsis", drag_altitude="subsatellite",
                                   orbits=1.0)
    p = sim.params
    args = (p["msis_epoch"], p["f107_sfu"], p["f107a_sfu"], p["ap"])
    kappa = inverse_scale_height(p, sim.model, np.array([0.0]))[0]  # Psi = 0: noon, the day level
    low = float(msis_density(p["altitude_km"] - 1.0, *args, night=False)[0])
    assert sim.model.rho_day * math.exp(kappa * 1000.0) == pytest.approx(low, rel=1e-12)


def _cli(*args: str) -> Run:
    """``tether-sim simulate --scenario paper_fig4 ARGS`` in this process (`--help` below runs the console)."""
    return cli("simulate", "--scenario", "paper_fig4", *args)


def test_cli_options_exist_with_units() -> None:
    out = subprocess.run([PY, "-m", "tether_sim.cli.main", "simulate", "--help"], capture_output=True, text=True,
                         timeout=60).stdout
    for opt in ("--drag-altitude", "--tether-model", "--tether-segments", "--tether-linear-density-kg-m",
                "--tether-diameter-m", "--tether-drag-coefficient", "--tether-axial-stiffness-n",
                "--tether-damping-ratio", "--density-scale-height-km"):
        assert opt in out


@pytest.mark.parametrize("args, field", [
    (("--tether-axial-stiffness-n", "0"), "tether_axial_stiffness_n"),
    (("--tether-segments", "0"), "tether_segments"),
    (("--tether-segments", "201"), "tether_segments"),
    (("--tether-linear-density-kg-m", "0.5"), "tether_linear_density_kg_m"),  # 500 kg > 10 x 20 kg
    (("--drag-altitude", "moon"), "drag_altitude"),
    (("--tether-diameter-m", "-1e-3"), "tether_diameter_m"),
    (("--tether-model", "beads"), "tether_linear_density_kg_m"),  # massless inner beads
])
def test_cli_bad_tether_values(args: tuple[str, ...], field: str) -> None:
    r = _cli(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]


def test_cli_rigid_tether_json() -> None:
    r = _cli("--orbits", "3", "--tether-diameter-m", "1e-3", "--tether-linear-density-kg-m", "4.6e-4",
             "--drag-altitude", "subsatellite", "--json")
    assert r.returncode == 0, r.stderr
    rep = json.loads(r.stdout)
    assert rep["derived"]["extended_model"] and rep["first_crossing"]["orbit"] < 3.0


# --- beads --------------------------------------------------------------------------------------------------


def _equilibrium_jacobian(n: int, lam: float, ea: float) -> tuple[np.ndarray, beads.BeadModel, float]:
    """Jacobian of (B1)-(B2) at the hanging equilibrium (theta = phi = 0), no drag, no damping."""
    sim = Simulation.from_scenario("paper_fig4", tether_model="beads", tether_segments=n,
                                   tether_linear_density_kg_m=lam, tether_axial_stiffness_n=ea, rho_day_kg_m3=0.0,
                                   rho_night_kg_m3=0.0, initial_theta_deg=0.0, orbits=0.1)
    m = beads.BeadModel.from_sim(sim)
    om2 = m.omega_rad_s ** 2
    t_sub = 3.0 * m.mass_sub_kg * om2 * 1000.0  # E3 at theta = 0
    y = m.initial_state(0.0, 0.0, 0.0, 0.0, 1000.0, 0.0, t_sub)
    rest = m.rest_lengths(1000.0)
    jac = np.empty((6 * n + 1, 6 * n + 1))
    beads._jac(y, n, m.radius_m, 1.0 / m.masses_kg, rest, 0.0, m.ea_n, m.damping(rest), m.omega_rad_s, False, jac)
    return jac, m, t_sub


def _z_frequencies(jac: np.ndarray, n: int) -> np.ndarray:
    """Out-of-plane mode frequencies (units of omega) from the z block of the Jacobian."""
    iz = [3 * n + 3 * j + 2 for j in range(n)]
    kz = jac[np.ix_(iz, [3 * j + 2 for j in range(n)])]
    return np.sort(np.sqrt(-np.linalg.eigvals(kz).real))


def _x_frequencies(jac: np.ndarray, n: int) -> np.ndarray:
    ix = [3 * n + 3 * j for j in range(n)]
    kx = jac[np.ix_(ix, [3 * j for j in range(n)])]
    return np.sort(np.sqrt(-np.linalg.eigvals(kx).real))


def test_bead_transverse_string_modes() -> None:
    """n pi / l sqrt(T / lambda), the tip mass (20 kg on a 0.46 kg tether) an almost fixed end, within 1 %."""
    n, lam = 20, 4.6e-4
    jac, m, t_sub = _equilibrium_jacobian(n, lam, 4e4)
    freqs = _z_frequencies(jac, n)
    # the tension grows towards the main body by lambda 3 omega^2 (l^2 - s^2) / 2: its mean over the string
    t_mean = t_sub + lam * 3.0 * m.omega_rad_s ** 2 * 1000.0 ** 2 / 3.0
    for k in (1, 2, 3):
        expect = k * math.pi / 1000.0 * math.sqrt(t_mean / lam) / m.omega_rad_s
        assert freqs[k] == pytest.approx(expect, rel=0.01)  # freqs[0]: the pendulum (out-of-plane libration)
    assert freqs[0] == pytest.approx(2.0, rel=0.01)  # the out-of-plane libration, 2 omega (E2)


def test_bead_axial_mode() -> None:
    """Fixed-free bar with a tip mass: beta tan(beta) = lambda l / m, Omega = beta / l sqrt(EA / lambda)."""
    n, lam, ea = 20, 4.6e-4, 4e4
    jac, m, _ = _equilibrium_jacobian(n, lam, ea)
    ratio = lam * 1000.0 / m.mass_sub_kg
    beta = 0.1
    for _ in range(100):  # Newton on beta tan(beta) - ratio
        beta -= (beta * math.tan(beta) - ratio) / (math.tan(beta) + beta / math.cos(beta) ** 2)
    expect = beta / 1000.0 * math.sqrt(ea / lam) / m.omega_rad_s
    assert _x_frequencies(jac, n)[0] == pytest.approx(expect, rel=0.01)
