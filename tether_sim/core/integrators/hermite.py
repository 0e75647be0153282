"""The quintic Hermite interpolant of one step (numba, no ROS): the dense output between an integrator's points
from the value, first and second derivative at both ends (extended's event samples)."""

from __future__ import annotations

from numba import njit

__all__ = ["hermite5"]


@njit(cache=True)
def hermite5(t: float, h: float, p0: float, d0: float, a0: float, p1: float, d1: float, a1: float
             ) -> tuple[float, float]:
    """Quintic Hermite interpolant (value, derivative) at offset ``t`` of a step of length ``h`` from value,
    first and second derivative at both ends."""
    s = t / h
    s2 = s * s
    s3 = s2 * s
    s4 = s3 * s
    s5 = s4 * s
    h00 = 1 - 10 * s3 + 15 * s4 - 6 * s5
    h10 = s - 6 * s3 + 8 * s4 - 3 * s5
    h20 = 0.5 * s2 - 1.5 * s3 + 1.5 * s4 - 0.5 * s5
    h01 = 10 * s3 - 15 * s4 + 6 * s5
    h11 = -4 * s3 + 7 * s4 - 3 * s5
    h21 = 0.5 * s3 - s4 + 0.5 * s5
    val = h00 * p0 + h * h10 * d0 + h * h * h20 * a0 + h01 * p1 + h * h11 * d1 + h * h * h21 * a1
    g00 = (-30 * s2 + 60 * s3 - 30 * s4)
    g10 = (1 - 18 * s2 + 32 * s3 - 15 * s4)
    g20 = (s - 4.5 * s2 + 6 * s3 - 2.5 * s4)
    g01 = (30 * s2 - 60 * s3 + 30 * s4)
    g11 = (-12 * s2 + 28 * s3 - 15 * s4)
    g21 = (1.5 * s2 - 4 * s3 + 2.5 * s4)
    der = (g00 * p0 + h * g10 * d0 + h * h * g20 * a0 + g01 * p1 + h * g11 * d1 + h * h * g21 * a1) / h
    return val, der
