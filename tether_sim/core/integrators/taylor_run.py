"""Whole runs on the Taylor kernels: one trajectory (either step rule) and batches of them (numba, no ROS).

A two-level density takes the adaptive steps of :mod:`tether_sim.core.integrators.taylor_adaptive`, a smooth
blend the fixed steps of :func:`tether_sim.core.integrators.taylor.run_fixed`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from tether_sim.core.integrators.taylor import MAX_CROSSINGS_BATCH, run_fixed
from tether_sim.core.integrators.taylor_adaptive import run_adaptive

__all__ = ["run", "run_batch", "run_batch_threads"]


@njit(cache=True)
def run(theta: float, w: float, psi0: float, psi_end: float, psi1: float, c_day: float, c_night: float,
        width: float, step: float, record: bool, out_psi: np.ndarray, out_theta: np.ndarray,
        out_w: np.ndarray, x_psi: np.ndarray, x_theta: np.ndarray, x_w: np.ndarray
        ) -> tuple[int, int, float, float, float]:
    """Integrate one trajectory from ``psi0`` to ``psi_end`` (rad).

    Writes the samples to ``out_*`` when ``record`` (index 0 is the initial state; then every point of the
    schedule: each arc between switches cut into :func:`~tether_sim.core.schedule.steps_in` equal intervals
    <= ``step``) and up to
    ``len(x_psi)`` horizontal crossings to ``x_*``.
    Returns (samples written, crossings found, theta, theta', max |theta|).  A two-level density
    (``width`` 0: C constant on each arc) takes adaptive steps (:func:`run_adaptive`, same samples); a smooth
    blend the schedule's fixed steps (:func:`run_fixed`), each with the density at its midpoint.
    """
    if width == 0.0:
        return run_adaptive(theta, w, psi0, psi_end, psi1, c_day, c_night, step, record, out_psi, out_theta,
                            out_w, x_psi, x_theta, x_w)
    return run_fixed(theta, w, psi0, psi_end, psi1, c_day, c_night, width, step, record, out_psi, out_theta,
                     out_w, x_psi, x_theta, x_w)


@njit(cache=True)
def _batch_one(k: int, theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
               psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
               first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
               max_abs: np.ndarray) -> None:
    """Trajectory ``k`` of a batch: the very :func:`run` of a single trajectory, without samples."""
    dummy = np.empty(1)
    x_psi = np.empty(MAX_CROSSINGS_BATCH)
    x_theta = np.empty(MAX_CROSSINGS_BATCH)
    x_w = np.empty(MAX_CROSSINGS_BATCH)
    _, nx, th, w, mx = run(theta0[k], w0[k], psi0[k], psi_end[k], psi1[k], c_day[k], c_night[k], width[k],
                           step[k], False, dummy, dummy, dummy, x_psi, x_theta, x_w)
    first_psi[k] = x_psi[0] if nx > 0 else np.nan
    n_cross[k] = nx
    theta_end[k] = th
    w_end[k] = w
    max_abs[k] = mx


@njit(cache=True)
def run_batch(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray, psi1: np.ndarray,
              c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray, step: np.ndarray,
              first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray, w_end: np.ndarray,
              max_abs: np.ndarray) -> None:
    """:func:`run` over many parameter sets, one after another (safe inside worker processes and threads)."""
    for k in range(theta0.shape[0]):
        _batch_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                   theta_end, w_end, max_abs)


@njit(cache=True, parallel=True)
def run_batch_threads(theta0: np.ndarray, w0: np.ndarray, psi0: np.ndarray, psi_end: np.ndarray,
                      psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, width: np.ndarray,
                      step: np.ndarray, first_psi: np.ndarray, n_cross: np.ndarray, theta_end: np.ndarray,
                      w_end: np.ndarray, max_abs: np.ndarray) -> None:
    """:func:`run_batch` spread over the machine's cores by numba threads (same results, element by element).

    Call it from one thread at a time: numba's default threading layer is not re-entrant.
    """
    for k in prange(theta0.shape[0]):
        _batch_one(k, theta0, w0, psi0, psi_end, psi1, c_day, c_night, width, step, first_psi, n_cross,
                   theta_end, w_end, max_abs)
