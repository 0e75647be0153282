"""The bead tether's compiled right-hand side and Jacobian, (B1)-(B2) of :mod:`tether_sim.core.beads`, and its geometry.

State y = (positions (n, 3), velocities (n, 3), damping work), in the main body's rotating orbital frame,
Psi = omega t; forces over omega^2.  Shared by :mod:`tether_sim.core.beads` (scipy's Radau, the bowed start)
and :mod:`tether_sim.core.integrators.beads_radau` (the compiled Radau IIA).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["rhs", "jacobian_blocks", "jacobian", "chord", "segment_lengths", "shape", "DASHPOT_RAMP_STRAIN"]

DASHPOT_RAMP_STRAIN = 1e-6
"""The dashpot of (B2) engages over the first e / L_j < this of a segment's strain: c e' min(1, e / (this L_j)),
so a segment going taut meets no jump of its tension (c e' would be one, and Radau would have to straddle it
with steps of ~1e-12 rad).  The tension differs from the Kelvin-Voigt law's by at most c |e'| there, nowhere
else; the working strain of a Dyneema tether at 160 km (~7e-6 for 0.5 mm) is beyond it."""


@njit(cache=True)
def rhs(psi: float, y: np.ndarray, n: int, big_r: float, inv_m: np.ndarray, m_sub_ratio: float,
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
            tension = el + damp[j] * omega * edot * min(1.0, e / (DASHPOT_RAMP_STRAIN * rest[j]))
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
def jacobian_blocks(y: np.ndarray, n: int, big_r: float, inv_m: np.ndarray, rest: np.ndarray, rest_rate0: float,
                ea: float, damp: np.ndarray, omega: float, hill: bool, kp: np.ndarray, kv: np.ndarray) -> None:
    """d(acceleration)/d(position) ``kp`` and d(acceleration)/d(velocity) ``kv`` of (B1)-(B2), drag left out.

    Both (n, 3, 3, 3): block [j, k] is the derivative of bead j's acceleration in bead j - 1 + k's position
    (rate): each bead couples to its neighbours only.  The drag is small and not stiff: Newton needs no more.
    """
    kp[:] = 0.0
    kv[:] = 0.0
    om2 = omega * omega
    for j in range(n):
        kv[j, 1, 0, 1] = 2.0
        kv[j, 1, 1, 0] = -2.0
        x, yy, z = y[3 * j], y[3 * j + 1], y[3 * j + 2]
        if hill:
            kp[j, 1, 0, 0] += 3.0
            kp[j, 1, 2, 2] -= 1.0
        else:
            px, py, pz = big_r + x, yy, z
            rr = math.sqrt(px * px + py * py + pz * pz)
            q3 = (big_r / rr) ** 3
            ph = (px / rr, py / rr, pz / rr)
            for a in range(3):
                for b in range(3):
                    kp[j, 1, a, b] -= q3 * ((1.0 if a == b else 0.0) - 3.0 * ph[a] * ph[b])
            kp[j, 1, 0, 0] += 1.0
            kp[j, 1, 1, 1] += 1.0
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
        ramp_len = DASHPOT_RAMP_STRAIN * rest[j]
        ramp = min(1.0, e / ramp_len)
        slope = cw * edot / ramp_len if e < ramp_len else 0.0  # d(c e' ramp)/de
        tension = k * e + cw * edot * ramp
        if tension <= 0.0:
            continue
        # d(edot)/dD = (I - u u^T) dv / d
        ud = u[0] * dv[0] + u[1] * dv[1] + u[2] * dv[2]
        pdv = (dv[0] - ud * u[0], dv[1] - ud * u[1], dv[2] - ud * u[2])
        for a in range(3):
            for b in range(3):
                proj = (1.0 if a == b else 0.0) - u[a] * u[b]
                gd[a, b] = (tension * proj / d + u[a] * ((k + slope) * u[b] + cw * ramp * pdv[b] / d)) / om2
                gv[a, b] = cw * ramp * u[a] * u[b] / om2
        for a in range(3):
            for b in range(3):
                kp[j, 1, a, b] -= gd[a, b] * inv_m[j]
                kv[j, 1, a, b] -= gv[a, b] * inv_m[j]
                if j > 0:
                    kp[j, 0, a, b] += gd[a, b] * inv_m[j]
                    kv[j, 0, a, b] += gv[a, b] * inv_m[j]
                    kp[j - 1, 1, a, b] -= gd[a, b] * inv_m[j - 1]
                    kv[j - 1, 1, a, b] -= gv[a, b] * inv_m[j - 1]
                    kp[j - 1, 2, a, b] += gd[a, b] * inv_m[j - 1]
                    kv[j - 1, 2, a, b] += gv[a, b] * inv_m[j - 1]


@njit(cache=True)
def jacobian(y: np.ndarray, n: int, big_r: float, inv_m: np.ndarray, rest: np.ndarray, rest_rate0: float, ea: float,
         damp: np.ndarray, omega: float, hill: bool, out: np.ndarray) -> None:
    """The Jacobian of (B1)-(B2) without the drag, dense ((6 n + 1) square): the blocks of :func:`jacobian_blocks`."""
    kp = np.empty((n, 3, 3, 3))
    kv = np.empty((n, 3, 3, 3))
    jacobian_blocks(y, n, big_r, inv_m, rest, rest_rate0, ea, damp, omega, hill, kp, kv)
    out[:, :] = 0.0
    for j in range(n):
        for a in range(3):
            out[3 * j + a, 3 * n + 3 * j + a] = 1.0
        for k in range(3):
            c = j - 1 + k
            if c < 0 or c >= n:
                continue
            for a in range(3):
                for b in range(3):
                    out[3 * n + 3 * j + a, 3 * c + b] = kp[j, k, a, b]
                    out[3 * n + 3 * j + a, 3 * n + 3 * c + b] = kv[j, k, a, b]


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
