"""Tether-angle sensor and reel encoder at the deployer (no ROS): what flight software would measure.

Each sample, taken at t_n = n / sensor_rate_hz of sim time, reports

    theta_m = Q(theta(t_n) + b + sigma e_theta),   phi_m = Q(phi(t_n) + b + sigma e_phi)     (S1)
    l_m = Q_l(l(t_n) + sigma_l e_l),                l'_m = (l_m,n - l_m,n-1) sensor_rate_hz   (S2)

with e ~ N(0, 1) white (a numpy Generator seeded by ``seed``: a run is
reproducible), b the constant bias, Q the rounding to the quantum, and it is
usable ``sensor_latency_s`` after t_n (:class:`SampleStream` keeps the samples
until then).  The plant is known at step ends only; theta and phi between two
step ends are the cubic Hermite interpolant of the two end states (error
O(h^4), ~1e-9 rad at 2 deg steps, far below sigma), the length is linear
(a held reel rate).

Defaults (schema ``sensor_*``), the class of the numbers: a tether-exit angle
sensor of a deployer (a potentiometer or optical encoder on a boom or
level-wind arm, as on SEDS and TSS) or a camera tracking the subsatellite
resolves ~0.1 deg: sigma = 0.1 deg, a residual alignment bias of 0.05 deg,
a 15-bit angle quantum (0.01 deg), 1 Hz after on-board filtering, 0.5 s of
processing and bus latency; a reel turns-counter encoder: 1 mm quantum and
noise (tether stretch and slip are slow, not white, and not modelled).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

__all__ = ["FIELDS", "Measurement", "SensorModel", "SampleStream", "hermite"]

FIELDS = ("stamp_s", "theta_rad", "phi_rad", "length_m", "length_rate_m_s")
"""The columns of a block of samples (:meth:`SensorModel.measure_block`), the fields of :class:`Measurement`."""


@dataclass(frozen=True)
class Measurement:
    """One sample of (S1)/(S2): taken at ``stamp_s`` (sim time), usable from ``stamp_s + latency``."""

    stamp_s: float
    theta_rad: float
    phi_rad: float
    length_m: float
    length_rate_m_s: float


T = TypeVar("T", float, np.ndarray)


def hermite(t: T, ta: float, tb: float, ya: float, va: float, yb: float, vb: float) -> T:
    """Cubic Hermite interpolant at ``t`` (a time or an array of them) of y (values ya, yb, slopes va, vb at ta, tb)."""
    h = tb - ta
    if h <= 0.0:
        return yb + 0.0 * t
    s = (t - ta) / h
    s2, s3 = s * s, s * s * s
    return ((2 * s3 - 3 * s2 + 1) * ya + (s3 - 2 * s2 + s) * h * va + (-2 * s3 + 3 * s2) * yb
            + (s3 - s2) * h * vb)


def _quantise(x: np.ndarray, q: float) -> np.ndarray:
    # np.round rounds half to even, as round() does: the same quantum for a scalar and for a block
    return x if q <= 0.0 else q * np.round(x / q)


class SensorModel:
    """(S1)/(S2) with the schema's ``sensor_*`` parameters and ``seed``."""

    def __init__(self, rate_hz: float = 1.0, latency_s: float = 0.5, angle_sigma_rad: float = math.radians(0.1),
                 angle_bias_rad: float = math.radians(0.05), angle_quantum_rad: float = math.radians(0.01),
                 length_sigma_m: float = 0.001, length_quantum_m: float = 0.001, seed: int = 0):
        self.rate_hz = float(rate_hz)
        self.period_s = 1.0 / self.rate_hz
        self.latency_s = float(latency_s)
        self.angle_sigma_rad = float(angle_sigma_rad)
        self.angle_bias_rad = float(angle_bias_rad)
        self.angle_quantum_rad = float(angle_quantum_rad)
        self.length_sigma_m = float(length_sigma_m)
        self.length_quantum_m = float(length_quantum_m)
        self.seed = int(seed)
        self.reset()

    @classmethod
    def from_params(cls, p: Mapping[str, Any]) -> SensorModel:
        """The sensor of the schema parameters ``p``."""
        return cls(p["sensor_rate_hz"], p["sensor_latency_s"], math.radians(p["sensor_angle_sigma_deg"]),
                   math.radians(p["sensor_angle_bias_deg"]), math.radians(p["sensor_angle_quantum_deg"]),
                   p["sensor_length_sigma_m"], p["sensor_length_quantum_m"], p["seed"])

    def reset(self) -> None:
        """Start over: the same seed gives the same noise."""
        self.rng = np.random.default_rng(self.seed)
        self._last_length: float | None = None

    def measure(self, stamp_s: float, theta: float, phi: float, length_m: float) -> Measurement:
        """One sample of the true ``theta``, ``phi`` (rad) and ``length_m`` taken at ``stamp_s``."""
        row = self.measure_block(np.array([stamp_s]), np.array([theta]), np.array([phi]), np.array([length_m]))[0]
        return Measurement(*(float(v) for v in row))

    def measure_block(self, stamp_s: np.ndarray, theta: np.ndarray, phi: np.ndarray,
                      length_m: np.ndarray) -> np.ndarray:
        """Samples of (S1)/(S2) at the stamps, in order: rows (stamp, theta, phi, l, l') of :data:`FIELDS`.

        The noise of k samples is one draw of k x 3 normals, the same numbers (and so the same samples) as
        k draws of 3 (numpy's Generator fills both in the same order).
        """
        e = self.rng.standard_normal((stamp_s.size, 3))
        qa, sig, bias = self.angle_quantum_rad, self.angle_sigma_rad, self.angle_bias_rad
        out = np.empty((stamp_s.size, 5))
        out[:, 0] = stamp_s
        out[:, 1] = _quantise(theta + bias + sig * e[:, 0], qa)
        out[:, 2] = _quantise(phi + bias + sig * e[:, 1], qa)
        lm = _quantise(length_m + self.length_sigma_m * e[:, 2], self.length_quantum_m)
        out[:, 3] = lm
        if stamp_s.size:
            prev = np.empty_like(lm)
            prev[1:] = lm[:-1]
            prev[0] = lm[0] if self._last_length is None else self._last_length
            out[:, 4] = (lm - prev) * self.rate_hz
            self._last_length = float(lm[-1])
        return out


class SampleStream:
    """The samples of a :class:`SensorModel` over a run known at step ends, released after the latency.

    :meth:`advance` takes the true state at the end of each step (any object with ``time_s``, ``theta_rad``,
    ``theta_rate_rad_s``, ``phi_rad``, ``phi_rate_rad_s``, ``length_m``); :meth:`ready` gives the samples
    usable at a time, in stamp order, once each.
    """

    def __init__(self, sensor: SensorModel):
        self.sensor = sensor
        self.reset()

    def reset(self) -> None:
        """Start over: no samples taken or pending."""
        self.sensor.reset()
        self._prev: tuple[float, float, float, float, float, float] | None = None
        self._next_n = 0
        self._pending = np.empty((0, 5))
        self.taken = 0

    def _stamps(self, time_s: float) -> np.ndarray:
        """The sample times n / rate not taken yet and at or before ``time_s``."""
        period = self.sensor.period_s
        n = self._next_n
        end = max(n, int((time_s + 1e-12) / period) - 1)
        while end * period <= time_s + 1e-12:
            end += 1
        while end > n and (end - 1) * period > time_s + 1e-12:
            end -= 1
        self._next_n = end
        return np.arange(n, end, dtype=float) * period

    def advance(self, time_s: float, theta: float, theta_rate: float, phi: float, phi_rate: float,
                length_m: float) -> None:
        """The true state at ``time_s`` (a step end): take every sample in (previous time, ``time_s``]."""
        cur = (time_s, theta, theta_rate, phi, phi_rate, length_m)
        t = self._stamps(time_s)
        if self._prev is None or t.size == 0:
            # the first state: the samples at or before it are taken at it
            one = np.ones_like(t)
            block = self.sensor.measure_block(t, theta * one, phi * one, length_m * one)
        else:
            ta, tha, wa, pha, pwa, la = self._prev
            f = (t - ta) / (time_s - ta) if time_s > ta else np.ones_like(t)
            block = self.sensor.measure_block(t, hermite(t, ta, time_s, tha, wa, theta, theta_rate),
                                              hermite(t, ta, time_s, pha, pwa, phi, phi_rate),
                                              la + f * (length_m - la))
        self.taken += t.size
        if t.size:
            self._pending = np.concatenate([self._pending, block]) if self._pending.size else block
        self._prev = cur

    def ready_block(self, time_s: float) -> np.ndarray:
        """The samples usable at ``time_s`` (stamp + latency <= time_s) as rows of :data:`FIELDS`, removed."""
        pend = self._pending
        k = int(np.searchsorted(pend[:, 0] + self.sensor.latency_s, time_s + 1e-12, side="right"))
        out, self._pending = pend[:k], pend[k:]
        return out

    def ready(self, time_s: float) -> list[Measurement]:
        """The samples usable at ``time_s`` (stamp + latency <= time_s), removed from the stream."""
        return [Measurement(*(float(v) for v in row)) for row in self.ready_block(time_s)]
