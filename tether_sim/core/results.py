"""What a run gives back: its state, its events and its samples (plain data, no ROS).

:class:`SimResult` holds every sample of :meth:`~tether_sim.core.simulation.Simulation.run` (the schedule's
step ends, :mod:`tether_sim.core.schedule`) and the events of the run (:class:`Crossing`, :class:`SlackEvent`);
:class:`State` is one instant (what a controller sees); :class:`BatchResult` the per-set results of
:func:`~tether_sim.core.batch.simulate_batch`.  :func:`energy` and :func:`jacobi_integral` are the
conserved quantities the tests check the integrators with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tether_sim.core.physics import TWO_PI
from tether_sim.errors import TetherSimError

__all__ = ["IntegrationError", "energy", "jacobi_integral", "State", "Crossing", "SlackEvent", "Event", "SimResult",
           "BatchResult"]


class IntegrationError(TetherSimError):
    """The integration produced a non-finite state (never returned as a silent NaN)."""

    def __init__(self, message: str):
        self.field = "integration"
        ValueError.__init__(self, message)  # the message names what went wrong itself (like BagError)


def energy(theta: np.ndarray | float, theta_prime: np.ndarray | float) -> np.ndarray:
    """Drag-free energy integral 0.5 theta'^2 + 1.5 sin^2 theta (theta' = dtheta/dPsi)."""
    return np.asarray(0.5 * np.asarray(theta_prime) ** 2 + 1.5 * np.sin(theta) ** 2)


def jacobi_integral(theta: np.ndarray | float, theta_prime: np.ndarray | float, phi: np.ndarray | float,
                    phi_prime: np.ndarray | float) -> np.ndarray:
    """Jacobi integral of (E1)-(E2) per l^2 (constant length, no drag): conserved.

    J = 1/2 (phi'^2 + cos^2 phi theta'^2) - 3/2 cos^2 phi cos^2 theta + 1/2 sin^2 phi; at phi = 0 it is
    :func:`energy` - 3/2.
    """
    cp2 = np.cos(phi) ** 2
    return np.asarray(0.5 * (np.asarray(phi_prime) ** 2 + cp2 * np.asarray(theta_prime) ** 2)
                      - 1.5 * cp2 * np.cos(theta) ** 2 + 0.5 * np.sin(phi) ** 2)


@dataclass(frozen=True)
class State:
    """The state of a run at one instant (the controller's input, the ROS joint state)."""

    psi_rad: float
    """True anomaly, rad (unwrapped)."""
    time_s: float
    """Simulated time since the start of the run, s."""
    theta_rad: float
    """In-plane angle from the local vertical, rad (positive: the subsatellite trails)."""
    theta_rate_rad_s: float
    """dtheta/dt, rad/s."""
    phi_rad: float
    """Out-of-plane angle, rad."""
    phi_rate_rad_s: float
    """dphi/dt, rad/s."""
    length_m: float
    """Tether length l, m."""
    length_rate_m_s: float
    """dl/dt, m/s (of the step that ended here; at the start, of the first step's law)."""
    tension_n: float
    """Tether tension (Eq. E3), N; <= 0 means slack."""


@dataclass(frozen=True)
class Crossing:
    """One crossing of the local horizontal (theta = +-90 deg + k 180 deg)."""

    psi_rad: float
    """True anomaly at the crossing, rad (unwrapped: grows by 2 pi per orbit)."""
    orbit: float
    """Orbits since the start of the run (Psi - Psi_start) / 2 pi."""
    time_s: float
    """Simulated time since the start of the run, s."""
    theta_rad: float
    """The horizontal crossed, rad (pi/2 or -pi/2 for the first crossing)."""
    theta_rate_rad_s: float
    """dtheta/dt at the crossing, rad/s."""

    @property
    def direction(self) -> int:
        """+1 when theta increases through the horizontal, -1 when it decreases."""
        return 1 if self.theta_rate_rad_s > 0 else -1

    def as_dict(self) -> dict[str, Any]:
        """The crossing as a JSON object."""
        return {"orbit": self.orbit, "orbit_number": int(math.floor(self.orbit)) + 1, "psi_rad": self.psi_rad,
                "time_s": self.time_s, "theta_rad": self.theta_rad, "theta_rate_rad_s": self.theta_rate_rad_s,
                "direction": self.direction}


@dataclass(frozen=True)
class SlackEvent:
    """The tether went slack (tension reached 0): the run stops there (the rigid-tether model ends)."""

    psi_rad: float
    orbit: float
    time_s: float
    theta_rad: float
    theta_rate_rad_s: float
    length_m: float

    def as_dict(self) -> dict[str, Any]:
        """The slack event as a JSON object."""
        return {"orbit": self.orbit, "psi_rad": self.psi_rad, "time_s": self.time_s, "theta_rad": self.theta_rad,
                "theta_rate_rad_s": self.theta_rate_rad_s, "length_m": self.length_m}


Event = Crossing | SlackEvent


@dataclass
class SimResult:
    """Samples at every step end (index 0: the initial state) and every horizontal crossing."""

    psi: np.ndarray
    theta: np.ndarray
    theta_prime: np.ndarray
    omega_rad_s: float
    psi_start: float
    crossings: list[Crossing] = field(default_factory=list)
    max_abs_theta: float = math.nan
    """Largest |theta| of the run, rad, including turning points inside steps (not only the samples)."""
    phi: np.ndarray | None = None
    """Out-of-plane angle of every sample, rad (zeros for an in-plane run)."""
    phi_prime: np.ndarray | None = None
    """dphi/dPsi of every sample."""
    length_m: np.ndarray | None = None
    """Tether length of every sample, m."""
    length_rate_m_s: np.ndarray | None = None
    """dl/dt of every sample, m/s (the law of the step ending at the sample; sample 0: the first step's)."""
    tension_values: np.ndarray | None = None
    """Tether tension of every sample, N (Eq. E3); None until :attr:`tension_n` computes it."""
    slack_events: list[SlackEvent] = field(default_factory=list)
    """The slack event that ended the run (empty: the tether stayed taut)."""
    tether_shape_m: np.ndarray | None = None
    """Bead positions at the end, (beads + 1, 3) from the main body in (radial, along-track, normal), m
    (``tether_model: beads``; None for the rigid tether)."""
    max_bow_m: float = math.nan
    """Largest distance of a bead from the chord over the samples, m (beads)."""
    tension_fn: Callable[[], np.ndarray] | None = field(default=None, repr=False, compare=False)
    """Computes the tensions on first use (the paper path: a run costs nothing for them)."""

    @property
    def tension_n(self) -> np.ndarray:
        """Tether tension of every sample, N (Eq. E3)."""
        if self.tension_values is None:
            self.tension_values = self.tension_fn() if self.tension_fn is not None else np.full(self.psi.size,
                                                                                                 math.nan)
        return self.tension_values

    def __post_init__(self) -> None:
        n = self.psi.size
        if self.phi is None:
            self.phi = np.zeros(n)
        if self.phi_prime is None:
            self.phi_prime = np.zeros(n)

    @property
    def phi_rate(self) -> np.ndarray:
        """dphi/dt of every sample, rad/s."""
        assert self.phi_prime is not None
        return self.phi_prime * self.omega_rad_s

    @property
    def time_s(self) -> np.ndarray:
        """Simulated time of every sample, s."""
        return (self.psi - self.psi_start) / self.omega_rad_s

    @property
    def orbit(self) -> np.ndarray:
        """Orbits since the start for every sample."""
        return (self.psi - self.psi_start) / TWO_PI

    @property
    def theta_rate(self) -> np.ndarray:
        """dtheta/dt of every sample, rad/s."""
        return self.theta_prime * self.omega_rad_s

    @property
    def first_crossing(self) -> Crossing | None:
        """The first horizontal crossing, or None."""
        return self.crossings[0] if self.crossings else None


@dataclass
class BatchResult:
    """Per-parameter-set results of :func:`simulate_batch` (arrays of one length)."""

    first_crossing_psi: np.ndarray
    """True anomaly of the first horizontal crossing, rad (NaN: none)."""
    first_crossing_orbit: np.ndarray
    """Orbits from the start to the first crossing (NaN: none)."""
    n_crossings: np.ndarray
    theta_end: np.ndarray
    theta_prime_end: np.ndarray
    max_abs_theta: np.ndarray
    """Largest |theta| over the run, rad."""
    slack_psi: np.ndarray
    """True anomaly of the slack event (tension 0, where the run ends), rad (NaN: taut throughout)."""
    slack_orbit: np.ndarray
    """Orbits from the start to the slack event (NaN: taut throughout)."""

    @property
    def slack(self) -> np.ndarray:
        """True where the tether went slack (the member's results end at its slack event)."""
        out: np.ndarray = np.isfinite(self.slack_psi)
        return out
