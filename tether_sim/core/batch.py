"""Many runs of the paper's model at once (compiled loop over parameter sets, no ROS)."""

from __future__ import annotations

import math

import numpy as np

from tether_sim.core.integrators import taylor as kernels
from tether_sim.core.integrators import taylor_lanes
from tether_sim.core.results import BatchResult
from tether_sim.errors import ParameterError

__all__ = ["simulate_batch", "BATCH_STEP_DEG", "BATCH_STEP_RAD"]


BATCH_STEP_DEG = 10.0
"""Default step of :func:`simulate_batch`, deg, for a smooth density blend (``width_rad`` > 0): the Taylor order
rule keeps the truncation below 1e-17 per step up to it (order 26 at 10 deg); at 30 deg the order cap (36) no
longer holds the bound.  A two-level batch (``width_rad`` 0) takes the adaptive steps of taylor.run_adaptive,
whatever the step, four trajectories at a time in the lanes of taylor_lanes."""
BATCH_STEP_RAD = math.radians(BATCH_STEP_DEG)


def simulate_batch(psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, orbits: float | np.ndarray,
                   step_rad: float | np.ndarray = BATCH_STEP_RAD, *, theta0: np.ndarray | None = None,
                   theta_prime0: np.ndarray | float = 0.0, psi0: np.ndarray | None = None,
                   width_rad: np.ndarray | float = 0.0, threads: bool = True) -> BatchResult:
    """Many runs at once, each with its own switch angle and drag parameters (compiled loop).

    Defaults are the paper's initial condition: ``psi0 = -psi1``,
    ``theta0 = asin(C_day / 3)``, ``theta' = 0``.  Any C >= 3 is an error.
    Two-level sets run in lock-step lanes (:mod:`~tether_sim.core.integrators.taylor_lanes`), each equal
    to its single run to the bit.  ``threads`` spreads the trajectories over the cores (numba threads; same
    numbers); pass False inside worker processes or threads of your own.

    A member whose tension reaches 0 (Eq. E3) ends there as its single run does
    (:mod:`~tether_sim.core.integrators.batch_slack`): ``slack_psi`` holds the event, the crossings and
    max |theta| stop there and the end state is the state there.  A member that starts slack is not refused
    (one bad set does not end a sweep, where :class:`~tether_sim.core.simulation.Simulation` refuses the run):
    it is flagged with ``slack_psi = psi0``, no crossing, its start as the end state.
    """
    psi1 = np.asarray(psi1, dtype=float)
    shape = psi1.shape
    flat = [np.broadcast_to(np.asarray(x, dtype=float), shape).ravel().copy()
            for x in (psi1, c_day, c_night, orbits, step_rad, theta_prime0, width_rad)]
    psi1f, cdf, cnf, orbf, stepf, wf, widthf = flat
    if np.any(cdf >= 3) or np.any(cnf >= 3):
        raise ParameterError("rho", "a parameter set has C_i >= 3: no steady state (drag beats gravity gradient)")
    if np.any(stepf <= 0):
        raise ParameterError("step_deg", "must be > 0")
    p0 = -psi1f if psi0 is None else np.broadcast_to(np.asarray(psi0, float), shape).ravel().copy()
    if theta0 is None:  # math.asin, as Simulation does, so a batch member is bit-identical to a single run
        th0 = np.array([math.asin(c / 3.0) for c in cdf])
    else:
        th0 = np.broadcast_to(np.asarray(theta0, float), shape).ravel().copy()
    pend = p0 + kernels.TWO_PI * orbf
    k = psi1f.size
    out = [np.empty(k) for _ in range(5)]
    ncross = np.empty(k, dtype=np.int64)
    kernel = taylor_lanes.run_batch_lanes_threads if threads and k > 1 else taylor_lanes.run_batch_lanes
    kernel(th0, wf, p0, pend, psi1f, cdf, cnf, widthf, stepf, out[0], ncross, out[1], out[2], out[3], out[4])
    first_psi, th_end, w_end, mx, slack = out
    return BatchResult(first_psi.reshape(shape), ((first_psi - p0) / kernels.TWO_PI).reshape(shape),
                       ncross.reshape(shape), th_end.reshape(shape), w_end.reshape(shape), mx.reshape(shape),
                       slack.reshape(shape), ((slack - p0) / kernels.TWO_PI).reshape(shape))
