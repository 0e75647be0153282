"""Extended Kalman filter of the libration on the design model (C1), from the sensor's samples (no ROS).

State x = (theta, theta', kappa), ' = d/dPsi, with the drag parameter of Eq. (2) written
C = kappa l_s / l (l_s the run's initial length, so kappa is C at l_s: the density times the design model's
C_D A R^2 / (2 m l_s), unknown, a random walk).  Between samples, (C1) with the encoder's reel rate::

    theta'' = C cos theta - 3/2 sin 2 theta - 2 (l'/l) (1 + theta'),   kappa' = 0 + noise      (E1)

integrated by RK4 (substeps <= 0.01 rad), the covariance by the Jacobian F = I + A h + A^2 h^2 / 2 of (E1);
the measurement is the sensed theta (H = (1, 0, 0), R = sigma^2 + quantum^2 / 12).  The density jumps at
the day/night switches (known from the orbit geometry): the kappa variance is raised by SWITCH_SPREAD^2 kappa^2
there.  The filter starts at the first sample with the steady-state covariance of the linearised filter
(python-control's :func:`control.dlqe`, the one place its estimator tools fit: :func:`control.create_estimator_iosystem`
is a linear time-invariant system for :func:`control.input_output_response`, not a per-sample nonlinear filter
with a variable interval and latency, so the EKF steps are the few lines below, compiled by numba: a
block of samples is predicted and fused in one call, :meth:`LibrationEKF.update_block`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from tether_sim.control.sensor import Measurement

__all__ = ["LibrationEKF", "Q_RATE", "Q_KAPPA", "SWITCH_SPREAD"]

Q_RATE = 1e-6
"""Process noise on theta'' (1/rad): what (E1) leaves out between samples (per rad of Psi)."""
Q_KAPPA = 1e-4
"""Relative random walk of kappa (1/rad): the density's drift along an arc (NRLMSIS: ~20 % per arc)."""
SWITCH_SPREAD = 0.3
"""Relative kappa spread added at a day/night switch (the band's day/night ratio is up to 1.56)."""
MAX_SUBSTEP_RAD = 0.01


@njit(cache=True)
def _f(theta: float, w: float, c: float, lam: float) -> tuple[float, float]:
    cos = math.cos(theta)
    return w, c * cos - 3.0 * math.sin(theta) * cos - 2.0 * lam * (1.0 + w)


@njit(cache=True)
def _mat3(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a b for 3 x 3 arrays (loops: no BLAS call to compile)."""
    for r in range(3):
        for q in range(3):
            out[r, q] = a[r, 0] * b[0, q] + a[r, 1] * b[1, q] + a[r, 2] * b[2, q]


@njit(cache=True)
def _propagate(x: np.ndarray, psi_a: float, psi_b: float, f_tot: np.ndarray, with_f: bool, omega: float,
               psi_start: float, l_s: float, length_m: float, length_rate_m_s: float, stamp_s: float) -> np.ndarray:
    """The mean of (E1) from ``psi_a`` to ``psi_b`` by RK4; with ``with_f`` the transition F into ``f_tot``."""
    th, w, kap = x[0], x[1], x[2]
    span = psi_b - psi_a
    n = max(1, int(math.ceil(span / MAX_SUBSTEP_RAD)))
    h = span / n
    a = np.zeros((3, 3))
    a[0, 1] = 1.0
    aa = np.empty((3, 3))
    step = np.empty((3, 3))
    tmp = np.empty((3, 3))
    if with_f:
        for r in range(3):
            for q in range(3):
                f_tot[r, q] = 1.0 if r == q else 0.0
    for i in range(n):
        t_s = (psi_a + i * h - psi_start) / omega
        length = length_m + length_rate_m_s * (t_s - stamp_s)
        c = kap * l_s / length
        lam = length_rate_m_s / (omega * length)
        if with_f:
            a[1, 0] = -c * math.sin(th) - 3.0 * math.cos(2.0 * th)
            a[1, 1] = -2.0 * lam
            a[1, 2] = l_s / length * math.cos(th)
            _mat3(a, a, aa)
            for r in range(3):
                for q in range(3):
                    step[r, q] = (1.0 if r == q else 0.0) + a[r, q] * h + aa[r, q] * (0.5 * h * h)
            _mat3(step, f_tot, tmp)
            f_tot[:, :] = tmp
        k1 = _f(th, w, c, lam)
        k2 = _f(th + 0.5 * h * k1[0], w + 0.5 * h * k1[1], c, lam)
        k3 = _f(th + 0.5 * h * k2[0], w + 0.5 * h * k2[1], c, lam)
        k4 = _f(th + h * k3[0], w + h * k3[1], c, lam)
        th += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        w += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    out = np.empty(3)
    out[0], out[1], out[2] = th, w, kap
    return out


@njit(cache=True)
def _filter_block(x: np.ndarray, p: np.ndarray, clock: np.ndarray, block: np.ndarray, omega: float,
                  psi_start: float, l_s: float, r: float, switches: np.ndarray) -> None:
    """Predict to and fuse each sample of ``block`` (rows of sensor.FIELDS) in order, in place.

    ``clock`` is (psi, l, l', stamp) of the last sample fused; the encoder's l, l' are taken as they are.
    """
    f = np.empty((3, 3))
    ft = np.empty((3, 3))
    fp = np.empty((3, 3))
    k = np.empty(3)
    for row in range(block.shape[0]):
        stamp = block[row, 0]
        psi_m = psi_start + omega * stamp
        if psi_m > clock[0]:
            xn = _propagate(x, clock[0], psi_m, f, True, omega, psi_start, l_s, clock[1], clock[2], clock[3])
            span = psi_m - clock[0]
            _mat3(f, p, fp)
            for i in range(3):
                for j in range(3):
                    ft[i, j] = f[j, i]
            _mat3(fp, ft, p)
            p[1, 1] += Q_RATE * span
            p[2, 2] += (Q_KAPPA * xn[2]) ** 2 * span
            # a day/night switch in between: the density jumped by an unknown amount
            crossed = False
            for sw in switches:
                if clock[0] < sw <= psi_m:
                    crossed = True
            if crossed:
                p[2, 2] += (SWITCH_SPREAD * xn[2]) ** 2
            x[:] = xn
            clock[0] = psi_m
        clock[1], clock[2], clock[3] = block[row, 3], block[row, 4], stamp
        s = p[0, 0] + r
        innov = block[row, 1] - x[0]
        for i in range(3):
            k[i] = p[i, 0] / s
        for i in range(3):
            x[i] = x[i] + k[i] * innov
        for i in range(3):
            for j in range(3):
                fp[i, j] = p[i, j] - k[i] * p[0, j]
        for i in range(3):
            for j in range(3):
                p[i, j] = 0.5 * (fp[i, j] + fp[j, i])


class LibrationEKF:
    """(E1) filtered from :class:`~tether_sim.control.sensor.Measurement` samples."""

    def __init__(self, omega_rad_s: float, psi_start: float, length_scale_m: float, kappa0: float,
                 angle_sigma_rad: float, angle_quantum_rad: float, switches: Sequence[float] = ()):
        self.omega = float(omega_rad_s)
        self.psi_start = float(psi_start)
        self.l_s = float(length_scale_m)
        self.kappa0 = float(kappa0)
        self.r = angle_sigma_rad ** 2 + angle_quantum_rad ** 2 / 12.0
        self.switches = [float(s) for s in switches]
        self._switches = np.array(self.switches, dtype=float)
        self._f_unused = np.empty((3, 3))
        self.reset()

    def reset(self) -> None:
        """Forget the estimate: start over at the run's start."""
        self.x: np.ndarray | None = None
        self.p = np.zeros((3, 3))
        self.psi = self.psi_start
        self.length_m = self.l_s
        self.length_rate_m_s = 0.0
        self.stamp_s = 0.0
        self.updates = 0

    def _q(self, span: float, kappa: float) -> np.ndarray:
        q = np.zeros((3, 3))
        q[1, 1] = Q_RATE * span
        q[2, 2] = (Q_KAPPA * kappa) ** 2 * span
        return q

    def _start(self, m: Measurement) -> None:
        """The first sample: theta measured, theta' = 0, kappa the design's nominal, the dlqe covariance."""
        import control  # python-control: only when a realistic run is asked for

        self.x = np.array([m.theta_rad, 0.0, self.kappa0])
        h = self.omega / 1.0  # one second of Psi: the covariance of a filter sampling each second
        th = m.theta_rad
        c = self.kappa0 * self.l_s / m.length_m
        a = np.array([[0.0, 1.0, 0.0], [-c * math.sin(th) - 3.0 * math.cos(2.0 * th), 0.0,
                                        self.l_s / m.length_m * math.cos(th)], [0.0, 0.0, 0.0]])
        fd = np.eye(3) + a * h + a @ a * (0.5 * h * h)
        _, p, _ = control.dlqe(fd, np.eye(3), np.array([[1.0, 0.0, 0.0]]), self._q(h, self.kappa0), [[self.r]])
        self.p = np.ascontiguousarray(p, dtype=float)
        self.p[1, 1] = max(self.p[1, 1], 1e-4)
        self.p[2, 2] += (SWITCH_SPREAD * self.kappa0) ** 2

    def update(self, m: Measurement) -> None:
        """Predict to the sample's stamp and fuse its theta; the encoder's l, l' are taken as they are."""
        self.update_block(np.array([[m.stamp_s, m.theta_rad, m.phi_rad, m.length_m, m.length_rate_m_s]]))

    def update_block(self, block: np.ndarray) -> None:
        """:meth:`update` with each sample of ``block`` (rows of :data:`~tether_sim.control.sensor.FIELDS`)."""
        if block.shape[0] == 0:
            return
        if self.x is None:
            m = Measurement(*(float(v) for v in block[0]))
            self.length_m, self.length_rate_m_s, self.stamp_s = m.length_m, 0.0, m.stamp_s
            self.psi = self.psi_start + self.omega * m.stamp_s
            self._start(m)
            self.updates += 1
            block = block[1:]
        assert self.x is not None
        clock = np.array([self.psi, self.length_m, self.length_rate_m_s, self.stamp_s])
        _filter_block(self.x, self.p, clock, np.ascontiguousarray(block), self.omega, self.psi_start, self.l_s,
                      self.r, self._switches)
        self.psi, self.length_m, self.length_rate_m_s, self.stamp_s = (float(v) for v in clock)
        self.updates += block.shape[0]

    def drag(self) -> tuple[float, float] | None:
        """(kappa, its standard deviation) of the last sample fused: C of Eq. (2) at l_s (None: no sample)."""
        if self.x is None:
            return None
        return float(self.x[2]), math.sqrt(max(float(self.p[2, 2]), 0.0))

    def estimate(self, psi: float) -> tuple[float, float, float, float] | None:
        """(theta, theta' per rad, l m, dl/dt m/s) predicted to ``psi``, the filter unchanged (None: no sample)."""
        if self.x is None:
            return None
        x = self.x
        if psi > self.psi:
            x = _propagate(self.x, self.psi, psi, self._f_unused, False, self.omega, self.psi_start, self.l_s,
                           self.length_m, self.length_rate_m_s, self.stamp_s)
        t_s = (psi - self.psi_start) / self.omega
        length = self.length_m + self.length_rate_m_s * (t_s - self.stamp_s)
        return float(x[0]), float(x[1]), length, self.length_rate_m_s
