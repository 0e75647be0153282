"""Library entry points: one run, a batch of runs, and a step-by-step stepper.

>>> from tether_sim.simulation import Simulation
>>> sim = Simulation.from_scenario("paper_fig4")
>>> result = sim.run()
>>> result.first_crossing.orbit  # doctest: +SKIP
8.4...

All three use the same compiled step (:mod:`tether_sim.kernels`), the same
step schedule (arcs between switches cut into equal steps no longer than
``step_deg``) and the same density rule (the density at a step's midpoint,
:meth:`DensityModel.step_density`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from . import kernels
from .density import DensityModel, make_model
from .physics import TetherConfig, libration_frequency, steady_angle
from .schema import ParameterError, load_scenario, validate

__all__ = ["Crossing", "SimResult", "Simulation", "Stepper", "BatchResult", "simulate_batch", "energy"]


def energy(theta: np.ndarray | float, theta_prime: np.ndarray | float) -> np.ndarray:
    """Drag-free energy integral 0.5 theta'^2 + 1.5 sin^2 theta (theta' = dtheta/dPsi)."""
    return 0.5 * np.asarray(theta_prime) ** 2 + 1.5 * np.sin(theta) ** 2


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
        return {"orbit": self.orbit, "orbit_number": int(math.floor(self.orbit)) + 1, "psi_rad": self.psi_rad,
                "time_s": self.time_s, "theta_rad": self.theta_rad, "theta_rate_rad_s": self.theta_rate_rad_s,
                "direction": self.direction}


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

    @property
    def time_s(self) -> np.ndarray:
        """Simulated time of every sample, s."""
        return (self.psi - self.psi_start) / self.omega_rad_s

    @property
    def orbit(self) -> np.ndarray:
        """Orbits since the start for every sample."""
        return (self.psi - self.psi_start) / kernels.TWO_PI

    @property
    def theta_rate(self) -> np.ndarray:
        """dtheta/dt of every sample, rad/s."""
        return self.theta_prime * self.omega_rad_s

    @property
    def first_crossing(self) -> Crossing | None:
        return self.crossings[0] if self.crossings else None


class Simulation:
    """One configured run: tether, orbit, density model, initial state and step.

    Parameters
    ----------
    params : mapping
        Schema values (see :mod:`tether_sim.schema`); missing keys take defaults.
    model : DensityModel, optional
        A density model to use instead of the one named in ``params``.
    """

    def __init__(self, params: Mapping[str, Any], model: DensityModel | None = None):
        self.params = validate(params)
        p = self.params
        self.config = TetherConfig.from_params(p)
        self.model = model if model is not None else make_model(p)
        self.psi1, self.psi2 = self.config.shadow
        # Name the knob the user turned: the densities of nrlmsis come from altitude and solar activity.
        day, night = ("rho_day_kg_m3", "rho_night_kg_m3") if self.model.name != "nrlmsis" else (
            "nrlmsis day density (set by altitude_km, f107_sfu, f107a_sfu, ap)",
            "nrlmsis night density (set by altitude_km, f107_sfu, f107a_sfu, ap)")
        self.c_day = self.config.check_density(self.model.rho_day, day)
        self.c_night = self.config.check_density(self.model.rho_night, night)
        self.psi_start = -self.psi1 if math.isnan(p["initial_psi_deg"]) else math.radians(p["initial_psi_deg"])
        c0 = self.drag_parameter_at(self.psi_start)
        self.theta_start = steady_angle(c0) if math.isnan(p["initial_theta_deg"]) else math.radians(
            p["initial_theta_deg"])
        self.theta_prime_start = p["initial_theta_rate_rad_s"] / self.config.omega_rad_s
        self.step_rad = math.radians(p["step_deg"])
        self.psi_end = self.psi_start + kernels.TWO_PI * p["orbits"]

    @classmethod
    def from_scenario(cls, scenario: str | None, **overrides: Any) -> "Simulation":
        """From a packaged scenario name or YAML path, with schema-named overrides."""
        return cls(load_scenario(scenario, overrides))

    def drag_parameter_at(self, psi: float) -> float:
        """C at true anomaly ``psi`` (the value used for a step starting there)."""
        return self.config.drag_parameter(self.model.density(psi))

    def summary(self) -> dict[str, Any]:
        """Derived quantities of the configuration (Eqs. 2-10), for reports and JSON."""
        cfg = self.config
        return {
            "orbit_radius_m": cfg.orbit_radius_m,
            "omega_rad_s": cfg.omega_rad_s,
            "period_s": cfg.period_s,
            "psi1_deg": math.degrees(self.psi1),
            "psi2_deg": math.degrees(self.psi2),
            **self.model.describe(),
            "C_day": self.c_day,
            "C_night": self.c_night,
            "theta0_day_deg": math.degrees(steady_angle(self.c_day)),
            "theta0_night_deg": math.degrees(steady_angle(self.c_night)),
            "p_day": libration_frequency(self.c_day),
            "p_night": libration_frequency(self.c_night),
            "ballistic": cfg.ballistic,
            "required_ballistic_day": cfg.required_ballistic(self.model.rho_day) if self.model.rho_day > 0 else None,
            "required_ballistic_night": (cfg.required_ballistic(self.model.rho_night)
                                         if self.model.rho_night > 0 else None),
        }

    def _max_samples(self) -> int:
        arcs = 2 * (int(self.params["orbits"]) + 2)
        return int(math.ceil((self.psi_end - self.psi_start) / self.step_rad)) + arcs + 2

    def run(self, max_crossings: int = 10000) -> SimResult:
        """Integrate the whole run; every step end is recorded."""
        m = self._max_samples()
        out = [np.empty(m) for _ in range(3)]
        xs = [np.empty(max_crossings) for _ in range(3)]
        n, nx, _, _, max_abs = kernels.run(self.theta_start, self.theta_prime_start, self.psi_start, self.psi_end,
                                           self.psi1, self.c_day, self.c_night, self.model.width_rad, self.step_rad,
                                           True, *out, *xs)
        res = SimResult(out[0][:n].copy(), out[1][:n].copy(), out[2][:n].copy(), self.config.omega_rad_s,
                        self.psi_start, max_abs_theta=float(max_abs))
        res.crossings = [self._crossing(xs[0][i], xs[1][i], xs[2][i]) for i in range(min(nx, max_crossings))]
        return res

    def _crossing(self, psi: float, theta: float, theta_prime: float) -> Crossing:
        om = self.config.omega_rad_s
        return Crossing(float(psi), float((psi - self.psi_start) / kernels.TWO_PI),
                        float((psi - self.psi_start) / om), float(theta), float(theta_prime * om))

    def stepper(self) -> "Stepper":
        """A step-at-a-time view of this run with the same schedule (for the ROS simulator)."""
        return Stepper(self)


class Stepper:
    """Advance one run one step at a time, with the density of each step supplied from outside.

    The schedule and the arithmetic are those of :meth:`Simulation.run`:
    ``peek()`` says where the next step starts and ends, ``advance(rho)``
    integrates it with density ``rho`` (kg/m^3) and returns the crossings
    it contained.
    """

    def __init__(self, sim: Simulation):
        self.sim = sim
        self._u = np.empty(kernels.ORDER_MAX + 2)
        self._s = np.empty(kernels.ORDER_MAX + 2)
        self._c = np.empty(kernels.ORDER_MAX + 2)
        self._cx = [np.empty(2) for _ in range(3)]
        self.reset()

    def reset(self) -> None:
        """Back to the initial state."""
        s = self.sim
        self.psi = s.psi_start
        self.theta = s.theta_start
        self.theta_prime = s.theta_prime_start
        self.steps = 0
        self._arc_start = self.psi
        self._arc_end = self.psi
        self._arc_n = 0
        self._arc_j = 0
        self._h = 0.0

    @property
    def done(self) -> bool:
        return bool(self.psi >= self.sim.psi_end - kernels.SNAP)

    @property
    def time_s(self) -> float:
        """Simulated time of the current state, s."""
        return (self.psi - self.sim.psi_start) / self.sim.config.omega_rad_s

    def peek(self) -> tuple[float, float]:
        """(psi at the start, psi at the end) of the next step, rad."""
        if self._arc_j >= self._arc_n:
            b, n = kernels.arc_steps(self.psi, self.sim.psi_end, self.sim.psi1, self.sim.step_rad)
            self._arc_start, self._arc_end, self._arc_n, self._arc_j = self.psi, b, n, 0
            self._h = (b - self.psi) / n
        j = self._arc_j
        end = self._arc_end if j + 1 == self._arc_n else self._arc_start + (j + 1) * self._h
        return self._arc_start + j * self._h, end

    def advance(self, rho: float) -> list[Crossing]:
        """Integrate the next step with density ``rho`` (kg/m^3); returns its horizontal crossings."""
        if rho < 0 or not math.isfinite(rho):
            raise ParameterError("density", f"must be a finite density >= 0 kg/m^3, got {rho!r}")
        psi_a, psi_b = self.peek()
        h = self._h
        c = self.sim.config.drag_parameter(rho)
        n = kernels.order_for(h)
        kernels.series(self.theta, self.theta_prime, c, n, self._u, self._s, self._c)
        th1, w1 = kernels.poly(self._u, n, h)
        m = kernels.step_crossings(self._u, n, h, self.theta, th1, *self._cx)
        found = [self.sim._crossing(psi_a + self._cx[0][i], self._cx[1][i], self._cx[2][i]) for i in range(m)]
        self.theta, self.theta_prime = float(th1), float(w1)
        self.psi = psi_b
        self._arc_j += 1
        self.steps += 1
        return found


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


def simulate_batch(psi1: np.ndarray, c_day: np.ndarray, c_night: np.ndarray, orbits: float | np.ndarray,
                   step_rad: float | np.ndarray, *, theta0: np.ndarray | None = None,
                   theta_prime0: np.ndarray | float = 0.0, psi0: np.ndarray | None = None,
                   width_rad: np.ndarray | float = 0.0, threads: bool = True) -> BatchResult:
    """Many runs at once, each with its own switch angle and drag parameters (compiled loop).

    Defaults are the paper's initial condition: ``psi0 = -psi1``,
    ``theta0 = asin(C_day / 3)``, ``theta' = 0``.  Any C >= 3 is an error.
    ``threads`` spreads the trajectories over the cores (numba threads; same
    numbers); pass False inside worker processes or threads of your own.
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
    kernel = kernels.run_batch_threads if threads and k > 1 else kernels.run_batch
    kernel(th0, wf, p0, pend, psi1f, cdf, cnf, widthf, stepf, out[0], ncross, out[1], out[2], out[3])
    first_psi, th_end, w_end, mx = out[0], out[1], out[2], out[3]
    return BatchResult(first_psi.reshape(shape), ((first_psi - p0) / kernels.TWO_PI).reshape(shape),
                       ncross.reshape(shape), th_end.reshape(shape), w_end.reshape(shape), mx.reshape(shape))
