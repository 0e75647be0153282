"""Flexible tether: lumped masses joined by tension-only elastic segments (``tether_model: beads``).

The reference model of tether dynamics (GTOSS, TetherSim, Tethers.jl): the
tether of rest length L is cut into N segments; bead 0 is the main body (on
its circular orbit, much heavier: it does not move), beads 1..N-1 carry the
tether's mass lambda L / N each, bead N is the subsatellite (m plus half a
segment).  Positions r_j are in the main body's rotating orbital frame (x
radial outward, y along the orbital velocity, z the orbit normal; m),
time is Psi = omega t and ``' = d/dPsi``.  Every bead obeys

    (B1) r_j'' = -2 z x r_j' + [(R + x_j), y_j, 0] - R^3 (R x_hat + r_j) / |R x_hat + r_j|^3
                 + (F_el + F_drag)_j / (m_j omega^2)

(central gravity relative to the orbiting main body, exact: large bows are
right; its linearisation is the Hill field 3x, 0, -z of the rigid model).
Segment j (beads j-1 and j, rest length L_j, extension e_j = |r_j - r_{j-1}| - L_j)
pulls both ends with

    (B2) T_j = max(0, EA e_j / L_j + c_j omega e_j')  if e_j > 0, else 0   (tension only: slack carries none)

c_j = 2 zeta sqrt(EA / L_j * mu_j), mu_j the reduced mass of its beads (zeta:
``tether_damping_ratio``, the damping ratio of the segment's axial mode).
Drag: the subsatellite as in the rigid model at its own altitude; segment
j carries 1/2 rho(h_j) C_Dt d (R omega)^2 |w_n| w_n |r_j - r_{j-1}|, half to
each end bead, w_n the wind normal to the segment and h_j the altitude of
its midpoint (``drag_altitude``, as the rigid model).  The reel pays out at
the main body: the deployer-side segment's rest length is
L(Psi) - (N - 1) L_0 / N while the others keep L_0 / N (the reeled material's
mass belongs to the main body; the bead masses stay those of the start).

Without drag, damping and reel, the Jacobi integral

    (B3) J = sum_j m_j [1/2 |r_j'|^2 - R x_j - 1/2 (x_j^2 + y_j^2) - (R^3/|R x_hat + r_j| - R^2)] omega^2
             + sum_j EA e_j^2 / (2 L_j)   (taut segments)

is conserved; with damping dJ/dt is minus the dashpot power, whose integral
the run carries as an extra state (``damping_work_j``).

Stiffness: the axial modes of a 20-segment Dyneema tether are ~1e5 times
faster than the libration, so the run uses scipy's Radau IIA (implicit,
L-stable, order 5) with a finite-difference Jacobian of the banded sparsity
(each bead couples to its neighbours only): its steps follow the libration
and the bow, not the axial period.  theta, phi and l reported are those of
the chord from the main body to the subsatellite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.sparse import csc_matrix, lil_matrix

__all__ = ["BeadModel", "BeadRun", "chord", "jacobi", "RTOL", "ATOL_M"]

RTOL = 1e-8
"""Relative tolerance of the Radau integration."""
ATOL_M = 1e-4
"""Absolute tolerance of positions (m) and velocities (m/rad)."""


@njit(cache=True)
def _rhs(psi: float, y: np.ndarray, n: int, big_r: float, inv_m: np.ndarray, m_sub_ratio: float,
         rest: np.ndarray, rest_rate0: float, ea: float, damp: np.ndarray, omega: float, d0: float,
         dt: float, kappa: float, wy: float, wz_amp: float, u_off: float, hill: bool, out: np.ndarray) -> None:
    """(B1)-(B2): y = (positions (n, 3), velocities (n, 3), damping work J); ``out`` the derivative.

    Forces are over omega^2 (kg m); ``inv_m`` 1/m_j; ``d0`` the subsatellite's drag scale (m, rho C_D A R^2/2m,
    per unit of its own mass: ``m_sub_ratio`` = m / m_N); ``dt`` = rho C_Dt d R^2 / 2 (kg/m^2 m: force per length
    over omega^2 per |w_n| w_n); ``rest_rate0`` dL_1/dPsi.
    """
    wz = wz_amp * math.cos(psi + u_off) if wz_amp != 0.0 else 0.0
    f = np.zeros((n, 3))
    power = 0.0
    px, py, pz, vx0, vy0, vz0 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    for j in range(n):
        x, yy, z = y[3 * j], y[3 * j + 1], y[3 * j + 2]
        vx, vy, vz = y[3 * n + 3 * j], y[3 * n + 3 * j + 1], y[3 * n + 3 * j + 2]
        dx, dy, dz = x - px, yy - py, z - pz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = dx / d, dy / d, dz / d
        e = d - rest[j]
        tension = 0.0
        if e > 0.0:
            edot = ux * (vx - vx0) + uy * (vy - vy0) + uz * (vz - vz0) - (rest_rate0 if j == 0 else 0.0)
            el = ea * e / rest[j]
            tension = el + damp[j] * omega * edot
            if tension < 0.0:
                tension = 0.0
            power += (tension - el) * edot
        tension /= omega * omega
        if j > 0:
            f[j - 1, 0] += tension * ux
            f[j - 1, 1] += tension * uy
            f[j - 1, 2] += tension * uz
        f[j, 0] -= tension * ux
        f[j, 1] -= tension * uy
        f[j, 2] -= tension * uz
        if dt != 0.0:
            wr = uy * wy + uz * wz
            nx, ny, nz = -wr * ux, wy - wr * uy, wz - wr * uz
            wn = math.sqrt(nx * nx + ny * ny + nz * nz)
            scale = dt * (math.exp(-kappa * 0.5 * (x + px)) if kappa != 0.0 else 1.0) * wn * d * 0.5
            if j > 0:
                f[j - 1, 0] -= scale * nx
                f[j - 1, 1] -= scale * ny
                f[j - 1, 2] -= scale * nz
            f[j, 0] -= scale * nx
            f[j, 1] -= scale * ny
            f[j, 2] -= scale * nz
        px, py, pz, vx0, vy0, vz0 = x, yy, z, vx, vy, vz
    # the subsatellite's own drag (per unit of its mass m: scaled to bead n's mass by m_sub_ratio)
    xs = y[3 * n - 3]
    w = math.sqrt(wy * wy + wz * wz)
    a = d0 * (math.exp(-kappa * xs) if kappa != 0.0 else 1.0) * w * m_sub_ratio
    for j in range(n):
        x, yy, z = y[3 * j], y[3 * j + 1], y[3 * j + 2]
        vx, vy, vz = y[3 * n + 3 * j], y[3 * n + 3 * j + 1], y[3 * n + 3 * j + 2]
        if hill:
            gx, gy, gz = 3.0 * x, 0.0, -z
        else:
            eps = (2.0 * x + (x * x + yy * yy + z * z) / big_r) / big_r
            q3 = math.exp(-1.5 * math.log1p(eps))  # (R / rho)^3
            gx = big_r * -math.expm1(-1.5 * math.log1p(eps)) - q3 * x + x
            gy = yy - q3 * yy
            gz = -q3 * z
        im = inv_m[j]
        out[3 * j] = vx
        out[3 * j + 1] = vy
        out[3 * j + 2] = vz
        out[3 * n + 3 * j] = 2.0 * vy + gx + f[j, 0] * im
        out[3 * n + 3 * j + 1] = -2.0 * vx + gy + f[j, 1] * im
        out[3 * n + 3 * j + 2] = gz + f[j, 2] * im
    out[3 * n * 2 - 2] -= a * wy
    out[3 * n * 2 - 1] -= a * wz
    out[6 * n] = power


@njit(cache=True)
def _jac(y: np.ndarray, n: int, big_r: float, inv_m: np.ndarray, rest: np.ndarray, rest_rate0: float, ea: float,
         damp: np.ndarray, omega: float, hill: bool, out: np.ndarray) -> None:
    """The Jacobian of (B1)-(B2) without the drag (small and not stiff: Radau's Newton needs no more)."""
    out[:, :] = 0.0
    om2 = omega * omega
    for j in range(n):
        for a in range(3):
            out[3 * j + a, 3 * n + 3 * j + a] = 1.0
        out[3 * n + 3 * j, 3 * n + 3 * j + 1] = 2.0
        out[3 * n + 3 * j + 1, 3 * n + 3 * j] = -2.0
        x, yy, z = y[3 * j], y[3 * j + 1], y[3 * j + 2]
        if hill:
            out[3 * n + 3 * j, 3 * j] += 3.0
            out[3 * n + 3 * j + 2, 3 * j + 2] -= 1.0
        else:
            px, py, pz = big_r + x, yy, z
            rr = math.sqrt(px * px + py * py + pz * pz)
            q3 = (big_r / rr) ** 3
            ph = (px / rr, py / rr, pz / rr)
            for a in range(3):
                for b in range(3):
                    out[3 * n + 3 * j + a, 3 * j + b] -= q3 * ((1.0 if a == b else 0.0) - 3.0 * ph[a] * ph[b])
            out[3 * n + 3 * j, 3 * j] += 1.0
            out[3 * n + 3 * j + 1, 3 * j + 1] += 1.0
    px, py, pz, vx0, vy0, vz0 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    gd = np.empty((3, 3))
    gv = np.empty((3, 3))
    for j in range(n):
        x, yy, z = y[3 * j], y[3 * j + 1], y[3 * j + 2]
        vx, vy, vz = y[3 * n + 3 * j], y[3 * n + 3 * j + 1], y[3 * n + 3 * j + 2]
        dv = (vx - vx0, vy - vy0, vz - vz0)
        dx, dy, dz = x - px, yy - py, z - pz
        px, py, pz, vx0, vy0, vz0 = x, yy, z, vx, vy, vz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        u = (dx / d, dy / d, dz / d)
        e = d - rest[j]
        if e <= 0.0:
            continue
        k = ea / rest[j]
        cw = damp[j] * omega
        edot = u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2] - (rest_rate0 if j == 0 else 0.0)
        tension = k * e + cw * edot
        if tension <= 0.0:
            continue
        # d(edot)/dD = (I - u u^T) dv / d
        ud = u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2]
        pdv = (dv[0] - ud * u[0], dv[1] - ud * u[1], dv[2] - ud * u[2])
        for a in range(3):
            for b in range(3):
                proj = (1.0 if a == b else 0.0) - u[a] * u[b]
                gd[a, b] = (tension * proj / d + u[a] * (k * u[b] + cw * pdv[b] / d)) / om2
                gv[a, b] = cw * u[a] * u[b] / om2
        for a in range(3):
            for b in range(3):
                out[3 * n + 3 * j + a, 3 * j + b] -= gd[a, b] * inv_m[j]
                out[3 * n + 3 * j + a, 3 * n + 3 * j + b] -= gv[a, b] * inv_m[j]
                if j > 0:
                    out[3 * n + 3 * j + a, 3 * (j - 1) + b] += gd[a, b] * inv_m[j]
                    out[3 * n + 3 * j + a, 3 * n + 3 * (j - 1) + b] += gv[a, b] * inv_m[j]
                    out[3 * n + 3 * (j - 1) + a, 3 * (j - 1) + b] -= gd[a, b] * inv_m[j - 1]
                    out[3 * n + 3 * (j - 1) + a, 3 * n + 3 * (j - 1) + b] -= gv[a, b] * inv_m[j - 1]
                    out[3 * n + 3 * (j - 1) + a, 3 * j + b] += gd[a, b] * inv_m[j - 1]
                    out[3 * n + 3 * (j - 1) + a, 3 * n + 3 * j + b] += gv[a, b] * inv_m[j - 1]


def chord(y: np.ndarray, n: int) -> tuple[float, float, float, float, float, float]:
    """(theta, theta', phi, phi', l, l') of the chord main body -> subsatellite (the rigid model's angles)."""
    x, yy, z = y[3 * n - 3: 3 * n]
    vx, vy, vz = y[6 * n - 3: 6 * n]
    ln = math.sqrt(x * x + yy * yy + z * z)
    lp = (x * vx + yy * vy + z * vz) / ln
    rho2 = x * x + yy * yy
    theta = math.atan2(-yy, -x)
    theta_p = (x * vy - yy * vx) / rho2
    phi = math.asin(z / ln)
    phi_p = (vz - z * lp / ln) / math.sqrt(rho2)
    return theta, theta_p, phi, phi_p, ln, lp


@dataclass
class BeadModel:
    """The bead tether of one run (SI, built by :meth:`from_sim`)."""

    n: int
    radius_m: float
    omega_rad_s: float
    masses_kg: np.ndarray
    mass_sub_kg: float
    ea_n: float
    zeta: float
    rest0_m: float
    """Rest length of every segment but the deployer-side one, m."""
    drag_scale_m_per_rho: float
    """C_D A R^2 / (2 m): times rho the rigid model's d0."""
    tether_drag_per_rho: float
    """C_Dt d R^2 / 2: times rho the segment drag scale (force per length over omega^2 per |w_n| w_n)."""
    wind: tuple[float, float, float]
    hill: bool = False
    """Linearised (Hill) gravity instead of the central field (verification against the rigid model)."""

    @classmethod
    def from_sim(cls, sim: Any, hill: bool = False) -> BeadModel:
        """The bead tether of the run ``sim`` (its parameters, start length); ``hill``: linearised (Hill) gravity."""
        p = sim.params
        n = int(p["tether_segments"])
        lam = p["tether_linear_density_kg_m"]
        length = sim.length_start_m
        m = p["mass_kg"]
        seg = lam * length / n
        masses = np.full(n, seg)
        masses[-1] = m + 0.5 * seg
        cfg = sim.config
        return cls(n, cfg.orbit_radius_m, cfg.omega_rad_s, masses, m, p["tether_axial_stiffness_n"],
                   p["tether_damping_ratio"], length / n, cfg.drag_scale_m(1.0),
                   p["tether_drag_coefficient"] * p["tether_diameter_m"] * cfg.orbit_radius_m ** 2 / 2.0,
                   sim.wind, hill)

    def damping(self, rest: np.ndarray) -> np.ndarray:
        """c_j of (B2), N s/m."""
        m = self.masses_kg
        mu = np.empty(self.n)
        mu[0] = m[0]
        mu[1:] = m[:-1] * m[1:] / (m[:-1] + m[1:])
        return np.asarray(2.0 * self.zeta * np.sqrt(self.ea_n / rest * mu))

    def rest_lengths(self, total_m: float) -> np.ndarray:
        """Rest length of every segment for a whole tether of ``total_m`` (the reel takes up the first), m."""
        rest = np.full(self.n, self.rest0_m)
        rest[0] = total_m - (self.n - 1) * self.rest0_m
        return rest

    def initial_state(self, theta: float, theta_p: float, phi: float, phi_p: float, length_m: float,
                      length_p: float, tension_sub_n: float) -> np.ndarray:
        """Beads on the straight rigid tether, moving with it, each segment stretched by its quasi-static tension.

        Along a straight tether turning with the rigid model's rates the specific force is s Lambda omega^2,
        Lambda = phi'^2 + cos^2 phi (1 + theta')^2 + 3 cos^2 phi cos^2 theta - 1 (the bracket of E3), so
        segment j carries T_j = T_sub + omega^2 Lambda (sum_{k >= j} m_k s_k - m l), T_sub the rigid model's
        tension at the subsatellite: the axial modes start at rest.
        """
        rest = self.rest_lengths(length_m)
        s_rest = np.cumsum(rest)
        ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
        lam = phi_p ** 2 + cp * cp * (1.0 + theta_p) ** 2 + 3.0 * cp * cp * ct * ct - 1.0
        outer = np.cumsum((self.masses_kg * s_rest)[::-1])[::-1]
        ten = np.maximum(tension_sub_n + self.omega_rad_s ** 2 * lam * (outer - self.mass_sub_kg * length_m), 0.0)
        s = np.cumsum(rest * (1.0 + ten / self.ea_n))
        rhat = np.array([-cp * ct, -cp * st, sp])
        d_theta = np.array([cp * st, -cp * ct, 0.0])
        d_phi = np.array([sp * ct, sp * st, cp])
        pos = s[:, None] * rhat
        # the reel pays out at the main body: every bead moves outward with l'
        vel = s[:, None] * (d_theta * theta_p + d_phi * phi_p) + length_p * rhat
        return np.concatenate([pos.ravel(), vel.ravel(), [0.0]])

    def sparsity(self) -> Any:
        """The Jacobian's pattern: bead j's acceleration depends on beads j-1, j, j+1 (positions and rates)."""
        n = self.n
        jac = lil_matrix((6 * n + 1, 6 * n + 1), dtype=np.int8)
        for j in range(n):
            for k in range(max(0, j - 1), min(n, j + 2)):
                for a in range(3):
                    for b in range(3):
                        jac[3 * n + 3 * j + a, 3 * k + b] = 1
                        jac[3 * n + 3 * j + a, 3 * n + 3 * k + b] = 1
            for a in range(3):
                jac[3 * j + a, 3 * n + 3 * j + a] = 1
        jac[6 * n, :6 * n] = 1
        # the subsatellite's drag depends on its altitude; the wind on nothing of the state
        return jac.tocsc()

    def jacobi(self, y: np.ndarray, rest: np.ndarray) -> float:
        """(B3) in J (kg m^2 / s^2), constant length."""
        n = self.n
        pos = y[:3 * n].reshape(n, 3)
        vel = y[3 * n:6 * n].reshape(n, 3)
        big_r = self.radius_m
        x, yy, z = pos[:, 0], pos[:, 1], pos[:, 2]
        eps = (2.0 * x + (x * x + yy * yy + z * z) / big_r) / big_r
        pot = -big_r * x - 0.5 * (x * x + yy * yy) - big_r * big_r * np.expm1(-0.5 * np.log1p(eps))
        if self.hill:
            pot = -1.5 * x * x + 0.5 * z * z
        om2 = self.omega_rad_s ** 2
        kin = 0.5 * np.sum(vel * vel, axis=1)
        seg = np.diff(np.vstack([np.zeros(3), pos]), axis=0)
        e = np.linalg.norm(seg, axis=1) - rest
        elastic = np.sum(np.where(e > 0.0, self.ea_n * e * e / (2.0 * rest), 0.0))
        return float(np.sum(self.masses_kg * (kin + pot)) * om2 + elastic)


def jacobi(model: BeadModel, y: np.ndarray, rest: np.ndarray) -> float:
    """(B3) of ``y`` (J); see :meth:`BeadModel.jacobi`."""
    return model.jacobi(y, rest)


@dataclass
class BeadRun:
    """Samples of a bead run: the chord at every step end, the bead shape at the end, the events."""

    psi: np.ndarray
    chord: np.ndarray
    """(samples, 6): theta, theta', phi, phi', l, l' of the chord."""
    tension_n: np.ndarray
    """Tension of the subsatellite's segment at every sample, N."""
    states: np.ndarray
    """(samples, 6 N + 1) bead states (positions m, velocities m/rad, damping work J)."""
    rest_m: np.ndarray
    """Rest length of the whole tether at every sample, m."""
    crossings: list[tuple[float, float, float]]
    """(psi, theta target, theta') of every horizontal crossing of the chord."""
    slack_samples: int
    """Samples with at least one slack segment."""
    rhs_calls: int


def _rigid_tension_n(sim: Any, la: float, lb: float) -> float:
    """Eq. (E3) of the rigid model at the start of ``sim`` (N): the subsatellite's quasi-static tension."""
    from tether_sim.core.integrators import extended

    a, b = sim.schedule.intervals()
    q = sim.step_q(sim.psi_start, sim.psi_start, sim.model.step_density(float(a[0]), float(b[0])), la, lb)
    y = np.array([sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, sim.length_start_m])
    return float(extended.tension_scaled(0.0, y, q)) * sim.config.tension_scale_n_per_m


def _rest_total(total_a: float, la: float, lb: float, t: float, a: float) -> float:
    """Rest length of the whole tether at ``t`` on an arc that starts at ``a`` with ``total_a`` (m)."""
    return total_a * math.exp(lb * (t - a)) if lb != 0.0 else total_a + la * (t - a)


class _Arc:
    """(B1)-(B2) on one arc for solve_ivp: right-hand side, sparse Jacobian, the chord's crossing event."""

    def __init__(self, model: BeadModel, a: float, la: float, lb: float, total_a: float, xp: np.ndarray,
                 rp: np.ndarray, kp: np.ndarray, buf: np.ndarray, jbuf: np.ndarray) -> None:
        self.model, self.a, self.la, self.lb, self.total_a = model, a, la, lb, total_a
        self.xp, self.rp, self.kp, self.buf, self.jbuf = xp, rp, kp, buf, jbuf
        self.inv_m, self.ratio = 1.0 / model.masses_kg, model.mass_sub_kg / model.masses_kg[-1]
        self.calls = 0

    def fun(self, t: float, yy: np.ndarray) -> np.ndarray:
        """dy/dPsi at ``t``, with the density and kappa interpolated between the step midpoints."""
        m, n, a, la, lb, total_a = self.model, self.model.n, self.a, self.la, self.lb, self.total_a
        self.calls += 1
        r = float(np.interp(t, self.xp, self.rp))
        kappa = float(np.interp(t, self.xp, self.kp))
        if lb != 0.0:
            tot = total_a * math.exp(lb * (t - a))
            rate = lb * tot
        else:
            tot = total_a + la * (t - a)
            rate = la
        rest = m.rest_lengths(tot)
        wy, wz_amp, u_off = m.wind
        _rhs(t, yy, n, m.radius_m, self.inv_m, self.ratio, rest, rate, m.ea_n, m.damping(rest), m.omega_rad_s,
             m.drag_scale_m_per_rho * r, m.tether_drag_per_rho * r, kappa, wy, wz_amp, u_off, m.hill, self.buf)
        return self.buf.copy()

    def jac(self, t: float, yy: np.ndarray) -> csc_matrix:
        """The Jacobian of :meth:`fun` in y, sparse (SuperLU, no multithreaded dense LU on a shared machine)."""
        m, la, lb = self.model, self.la, self.lb
        tot = _rest_total(self.total_a, la, lb, t, self.a)
        rest = m.rest_lengths(tot)
        _jac(yy, m.n, m.radius_m, self.inv_m, rest, lb * tot if lb != 0.0 else la, m.ea_n, m.damping(rest),
             m.omega_rad_s, m.hill, self.jbuf)
        return csc_matrix(self.jbuf)

    def radial(self, t: float, yy: np.ndarray) -> float:
        """The subsatellite's radial x: the chord crosses the horizontal where it is 0."""
        return float(yy[3 * self.model.n - 3])


def _tensions(model: BeadModel, states: np.ndarray, rest_totals: list[float]) -> tuple[np.ndarray, int]:
    """(tension of the subsatellite's segment at every sample (N), samples with a slack segment)."""
    ten = np.empty(states.shape[0])
    slack = 0
    for i, st in enumerate(states):
        rest = model.rest_lengths(rest_totals[i])
        e = segment_lengths(st, model.n) - rest
        ten[i] = max(0.0, model.ea_n * e[-1] / rest[-1])
        slack += int(np.any(e <= 0.0))
    return ten, slack


def integrate(model: BeadModel, sim: Any, max_events: int = 10000) -> BeadRun:
    """Integrate (B1)-(B2) over the run of ``sim`` arc by arc (between its switches), sampling at step ends.

    The density inside an arc interpolates the step densities of the library's rule (the value at each
    step's midpoint) linearly: on the paper's two-level arcs it is the arc's constant level.
    """
    n = model.n
    pa, pb = sim.schedule.intervals()
    mids = 0.5 * (pa + pb)
    rho_steps = sim._step_densities(pa, pb)
    kappa_steps = sim._kappa(mids)
    edges = np.concatenate([[sim.psi_start], sim.switches(), [sim.psi_end]])
    la0, lb0 = sim.law_coefficients(sim.psi_start)
    total = sim.length_start_m
    y = model.initial_state(sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, total,
                            la0 + lb0 * total, _rigid_tension_n(sim, la0, lb0))
    out_psi = [sim.psi_start]
    out_y = [y.copy()]
    out_rest = [total]
    crossings: list[tuple[float, float, float]] = []
    calls = 0
    theta_prev = chord(y, n)[0]
    buf = np.empty(6 * n + 1)
    jbuf = np.empty((6 * n + 1, 6 * n + 1))
    for a, b in zip(edges[:-1], edges[1:]):
        la, lb = sim.law_coefficients(a)
        total_a = total
        inside = (mids > a) & (mids < b)
        arc = _Arc(model, a, la, lb, total_a, mids[inside], rho_steps[inside], kappa_steps[inside], buf, jbuf)
        t_eval = pb[(pb > a + 1e-12) & (pb <= b + 1e-12)]
        sol = solve_ivp(arc.fun, (a, b), y, method="Radau", t_eval=t_eval, events=arc.radial, rtol=RTOL,
                        atol=ATOL_M, jac=arc.jac)
        calls += arc.calls
        if sol.status != 0:
            from tether_sim.core.results import IntegrationError
            raise IntegrationError(f"the bead tether's integration failed at Psi = {sol.t[-1]:.6g}: {sol.message}")
        for te, ye in zip(sol.t_events[0], sol.y_events[0]):
            th, thp = chord(ye, n)[:2]
            th = theta_prev + math.remainder(th - theta_prev, 2.0 * math.pi)
            target = 0.5 * math.pi + math.pi * round((th - 0.5 * math.pi) / math.pi)
            if len(crossings) < max_events:
                crossings.append((float(te), target, thp))
        for k in range(sol.t.size):
            t = float(sol.t[k])
            out_psi.append(t)
            out_y.append(sol.y[:, k].copy())
            out_rest.append(_rest_total(total_a, la, lb, t, a))
            th = chord(sol.y[:, k], n)[0]
            theta_prev = theta_prev + math.remainder(th - theta_prev, 2.0 * math.pi)
        y = sol.y[:, -1].copy()
        total = _rest_total(total_a, la, lb, b, a)
    states = np.array(out_y)
    chords = np.array([chord(st, n) for st in states])
    chords[:, 0] = np.unwrap(chords[:, 0])
    ten, slack = _tensions(model, states, out_rest)
    return BeadRun(np.array(out_psi), chords, ten, states, np.array(out_rest), crossings, slack, calls)


def segment_lengths(y: np.ndarray, n: int) -> np.ndarray:
    """|r_j - r_{j-1}| of every segment, m."""
    pos = y[:3 * n].reshape(n, 3)
    return np.asarray(np.linalg.norm(np.diff(np.vstack([np.zeros(3), pos]), axis=0), axis=1))


def shape(y: np.ndarray, n: int) -> tuple[np.ndarray, float]:
    """(bead positions (n + 1, 3) from the main body, in (radial, along-track, normal) m; the largest bow m).

    The bow is the largest distance of a bead from the chord main body -> subsatellite.
    """
    pos = np.vstack([np.zeros(3), y[:3 * n].reshape(n, 3)])
    u = pos[-1] / np.linalg.norm(pos[-1])
    off = pos - np.outer(pos @ u, u)
    return pos, float(np.max(np.linalg.norm(off, axis=1)))
