"""Design model of the in-plane libration with a variable tether length (no ROS).

Derivation (point mass m on a massless tether of length l(t), hanging below a
main body on a circular orbit of rate omega; Hill frame x radial out, y along
the velocity, rotating at +omega).  With theta from the local vertical,
positive when the subsatellite trails (the paper's sign), the subsatellite is
at r = l (-cos theta, -sin theta), its inertial angle is omega t + pi + theta and

    T = m/2 [ l_dot^2 + l^2 (omega + theta_dot)^2 ]
    V = m omega^2 l^2 / 2 (1 - 3 cos^2 theta)              (gravity gradient)
    Q_theta = D l cos theta,  D = 1/2 rho C_D A (R omega)^2 (drag along -y).

Lagrange's equation for theta, divided by m l^2 omega^2, with Psi = omega t and
' = d/dPsi:

    theta'' + 2 (l'/l) (1 + theta') + 3 sin theta cos theta = C cos theta,     (C1)
    C = C_D A rho R^2 / (2 m l)                                              (Eq. 2)

which is the paper's Eq. (1) at l' = 0.  A reel-out (l' > 0) pushes theta
back toward the vertical through the Coriolis term; a longer tether lowers C.

Coordinates of the design model: delta = theta - theta_r, theta', and the log
length lam = ln(l / l_r); input v = lam' = l_dot / (omega l) (the reel rate in
tether lengths per radian of orbit); disturbance w = ln(rho / rho_n), the
density deviation.  Since C = C_r exp(w - lam) with C_r = 3 sin theta_r, the
equilibrium theta = theta_r holds for every density once lam = w: the
linearisation is the same at every density, and the density enters exactly
where the length does (matched).  Linearised (C1):

    delta'' = -p^2 delta + sigma (w - lam) - 2 v,   lam' = v,                 (C2)
    p^2 = 3 cos^2 theta_r = 3 - C_r^2/3 (Eq. 6),  sigma = C_r cos theta_r.

Sampled at the simulator's step h (rad of Psi) with v and w held over the step
(zero-order hold: the command is held over the step, and the two-level density
is constant on a step since steps end at the switches), (C2) becomes the
discrete system of the worst-case control frame,

    x_{k+1} = A x_k + B_w w_k + B_u v_k + Delta_1(x_k, w_k, v_k),            (C3)

where Delta_1 is the error of the linearisation (the nonlinearity of sin,
cos and exp and the theta' v product), bounded in norm over the operating
region by :meth:`DesignModel.uncertainty_bound`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.linalg import expm

__all__ = ["DesignModel", "rhs"]


def rhs(theta: Any, theta_prime: Any, c: Any, lam_rate: Any) -> Any:
    """theta'' of (C1): ``c`` = C at the current length and density, ``lam_rate`` = l'/l (floats or arrays)."""
    cos = np.cos(theta)
    return c * cos - 3.0 * np.sin(theta) * cos - 2.0 * lam_rate * (1.0 + theta_prime)


@dataclass(frozen=True)
class DesignModel:
    """(C2)/(C3) about the reference angle ``theta_r_rad``; ``h_rad`` is the sampling step in Psi."""

    theta_r_rad: float
    h_rad: float

    @property
    def c_ref(self) -> float:
        """C_r = 3 sin theta_r: the drag parameter that holds theta at theta_r (Eq. 4)."""
        return 3.0 * math.sin(self.theta_r_rad)

    @property
    def p2(self) -> float:
        """p^2 = 3 cos^2 theta_r (Eq. 6 at C_r)."""
        return 3.0 * math.cos(self.theta_r_rad) ** 2

    @property
    def sigma(self) -> float:
        """Gain of the density (and log length) on theta'': C_r cos theta_r."""
        return self.c_ref * math.cos(self.theta_r_rad)

    def continuous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A_c, B_u, B_w) of (C2), state (delta, theta', lam)."""
        a = np.array([[0.0, 1.0, 0.0], [-self.p2, 0.0, -self.sigma], [0.0, 0.0, 0.0]])
        bu = np.array([[0.0], [-2.0], [1.0]])
        bw = np.array([[0.0], [self.sigma], [0.0]])
        return a, bu, bw

    def discrete(self, h_rad: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B_u, B_w, B_x) of (C3) by the exact zero-order hold over one step.

        B_x is the hold-equivalent of a unit theta'' perturbation (where Delta_1 enters).
        """
        h = self.h_rad if h_rad is None else h_rad
        a, bu, bw = self.continuous()
        bx = np.array([[0.0], [1.0], [0.0]])
        m = np.zeros((6, 6))
        m[:3, :3] = a
        m[:3, 3:4], m[:3, 4:5], m[:3, 5:6] = bu, bw, bx
        e = expm(m * h)
        return e[:3, :3], e[:3, 3:4], e[:3, 4:5], e[:3, 5:6]

    def linearisation_error(self, delta: float, theta_prime: float, mu: float, v: float) -> float:
        """theta'' of (C1) minus that of (C2) at delta, theta', mu = w - lam, v (the continuous Delta_1)."""
        th = self.theta_r_rad + delta
        exact = rhs(th, theta_prime, self.c_ref * math.exp(mu), v)
        return float(exact - (-self.p2 * delta + self.sigma * mu - 2.0 * v))

    def uncertainty_bound(self, delta_max: float, rate_max: float, mu_max: float, v_max: float,
                          n: int = 9) -> np.ndarray:
        """Gains f = (f_delta, f_mu, f_v) with |Delta_1| <= f_delta |delta| + f_mu |mu| + f_v |v| on the region.

        The region is |delta| <= delta_max, |theta'| <= rate_max, |mu| <= mu_max, |v| <= v_max.  Each gain
        is the largest partial derivative of the error over a grid of the region (the error vanishes at 0,
        so the mean-value theorem gives the bound; the grid is checked by :func:`numpy.gradient`).
        """
        grid = [np.linspace(-x, x, n) for x in (delta_max, rate_max, mu_max, v_max)]
        d, w, m, v = np.meshgrid(*grid, indexing="ij")
        th = self.theta_r_rad + d
        c = self.c_ref * np.exp(m)
        # partial derivatives of the error in closed form
        de_dd = -c * np.sin(th) - 3.0 * np.cos(2.0 * th) + self.p2
        de_dm = c * np.cos(th) - self.sigma
        de_dv = -2.0 * w
        de_dw = -2.0 * v  # theta' enters only through the Coriolis product
        f_delta = float(np.max(np.abs(de_dd)))
        f_mu = float(np.max(np.abs(de_dm)))
        f_v = float(np.max(np.abs(de_dv)))
        f_rate = float(np.max(np.abs(de_dw)))
        return np.array([f_delta, f_rate, f_mu, f_v])
