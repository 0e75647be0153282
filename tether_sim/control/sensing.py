"""A law behind the sensor and the estimator (no ROS): ``sensing: realistic``.

:class:`SensedLaw` is called like a law, with the TRUE state at the start of each step (from
:meth:`Simulation.run(controller=...) <tether_sim.core.simulation.Simulation.run>` or the controller node);
it feeds that state to the sensor (:class:`~tether_sim.control.sensor.SampleStream`), gives the samples
usable by now (after the latency) to the filter (:class:`~tether_sim.control.estimator.LibrationEKF`), and
calls the law with the filter's estimate only.  Until the first sample is usable the reel holds (0 m/s).
Psi and the sensor clock come from ``psi_rad`` alone, so the library loop and the ROS loop (whose Psi is
snapped to the schedule) see the same samples and the same noise for a seed.

The estimation errors (estimate minus truth at each command) give :meth:`errors`: the RMS of theta and
dtheta/dt reported in ``tether-sim simulate --json`` (``controller.estimator``).
"""

from __future__ import annotations

import math
from typing import Any

from tether_sim.control.estimator import LibrationEKF
from tether_sim.control.laws import ControlLaw, LawInput, StateLike
from tether_sim.control.sensor import SampleStream, SensorModel

__all__ = ["SensedLaw", "FILTER_DENSITY_RSD"]

FILTER_DENSITY_RSD = 0.002
"""Largest relative standard deviation of the EKF's kappa that a law taking the filter's density uses (one to
three steps after a day/night switch, where (E1) raised its variance; 1 to 4 % off the arc's density then)."""


class SensedLaw:
    """``law`` fed by the sensor model and the EKF of (E1); attributes not defined here are the law's."""

    def __init__(self, law: ControlLaw, psi_start: float, length_start_m: float):
        p = law.params
        self.law = law
        self.name = law.name
        self.sensor = SensorModel.from_params(p)
        self.stream = SampleStream(self.sensor)
        rho_n = math.sqrt(p["controller_rho_min_kg_m3"] * p["controller_rho_max_kg_m3"])
        self.psi_start = float(psi_start)
        self.ekf = LibrationEKF(law.omega, psi_start, length_start_m, law.k_rho * rho_n / length_start_m,
                                self.sensor.angle_sigma_rad, self.sensor.angle_quantum_rad, law._switch_list)
        self.reset()

    def __getattr__(self, name: str) -> Any:  # schedule, schedule_solves, limits, ...: the law's own
        if name == "law":
            raise AttributeError(name)
        return getattr(self.law, name)

    def reset(self) -> None:
        """Start over: law, sensor stream and filter."""
        self.law.reset()
        self.stream.reset()
        self.ekf.reset()
        self._err: list[tuple[float, float, float]] = []
        self.last_command_m_s = 0.0

    def snap_psi(self, psi: float) -> float:
        """``psi`` snapped onto the law's step grid."""
        return self.law.snap_psi(psi)

    def __call__(self, state: StateLike) -> float:
        """The law's reel-rate command from the filter's estimate of ``state``, m/s."""
        psi = state.psi_rad
        t = (psi - self.psi_start) / self.law.omega
        self.stream.advance(t, state.theta_rad, state.theta_rate_rad_s, float(getattr(state, "phi_rad", 0.0)),
                            float(getattr(state, "phi_rate_rad_s", 0.0)), state.length_m)
        self.ekf.update_block(self.stream.ready_block(t))
        est = self.ekf.estimate(psi)
        if est is None:
            self.last_command_m_s = 0.0
            return 0.0
        th, w, length, lrate = est
        om = self.law.omega
        if self.law.FILTER_DENSITY:
            self.law.filter_density = self.filter_density()
        self._err.append((th - state.theta_rad, w * om - state.theta_rate_rad_s, length - state.length_m))
        u = float(self.law(LawInput(psi, t, th, w * om, length, lrate)))
        self.last_command_m_s = u
        return u

    def filter_density(self) -> float:
        """The EKF's density in the design model's terms, kg/m^3: kappa l_s / k_rho of (E1), NaN until its
        relative standard deviation is at most FILTER_DENSITY_RSD (the first samples of an arc)."""
        drag = self.ekf.drag()
        if drag is None or not drag[0] > 0.0 or drag[1] > FILTER_DENSITY_RSD * drag[0]:
            return math.nan
        return drag[0] * self.ekf.l_s / self.law.k_rho

    def errors(self) -> dict[str, float]:
        """RMS estimation errors over the commands so far: theta (deg), dtheta/dt (rad/s), length (m)."""
        n = len(self._err)
        if n == 0:
            return {"samples": 0.0, "theta_rms_deg": math.nan, "theta_rate_rms_rad_s": math.nan,
                    "length_rms_m": math.nan}
        return {"samples": float(self.stream.taken),
                "theta_rms_deg": math.degrees(math.sqrt(math.fsum(e[0] ** 2 for e in self._err) / n)),
                "theta_rate_rms_rad_s": math.sqrt(math.fsum(e[1] ** 2 for e in self._err) / n),
                "length_rms_m": math.sqrt(math.fsum(e[2] ** 2 for e in self._err) / n)}
