"""Reel-rate control laws: the law interface, the reel limits, the density estimate and the Rupp-type law (no ROS).

A law is a callable ``law(state) -> dl/dt`` (m/s) taking the state at the
START of a step (:class:`tether_sim.core.results.State`, or anything with its
attribute names) and returning the reel rate held over that step, as
:meth:`Simulation.run(controller=...) <tether_sim.core.simulation.Simulation.run>`
and the ``controller`` node call it.  Laws keep memory between calls (the
density estimate and the preview); :meth:`ControlLaw.reset` starts over.
The robust worst-case design is :mod:`tether_sim.control.robust`.

Every command goes through :class:`ReelLimits` last: the reel rate within
``controller_max_reel_rate_m_s``, the length within
``[controller_min_length_m, controller_max_length_m]`` at the end of the step,
and never a shortening below the length where C_i reaches
``controller_max_drag_parameter`` (< 3) for the densest air the law must
expect (the top of its density band, or a denser estimate).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.core.density import run_span
from tether_sim.core.physics import SNAP, TetherConfig, drag_parameter
from tether_sim.core.schedule import Schedule, run_schedule
from tether_sim.errors import ParameterError

__all__ = ["StateLike", "LawInput", "ReelLimits", "DensityEstimator", "ControlLaw", "RuppLaw"]


class StateLike(Protocol):
    """What a control law reads of a state (:class:`~tether_sim.core.simulation.State` conforms)."""
    # read-only members, so that a frozen State (or any object with these attributes) conforms
    @property
    def psi_rad(self) -> float:
        """Orbit angle Psi, rad."""
    @property
    def theta_rad(self) -> float:
        """Libration angle theta, rad."""
    @property
    def theta_rate_rad_s(self) -> float:
        """Libration rate d theta / dt, rad/s."""
    @property
    def length_m(self) -> float:
        """Tether length l, m."""
    @property
    def length_rate_m_s(self) -> float:
        """Reel rate dl / dt, m/s."""


@dataclass(frozen=True)
class LawInput:
    """A law's view of one sample when it is not the run's own :class:`~tether_sim.core.results.State`: the
    controller node's received sample, or the estimate of ``realistic`` sensing (:class:`StateLike`)."""

    psi_rad: float
    time_s: float
    theta_rad: float
    theta_rate_rad_s: float
    length_m: float
    length_rate_m_s: float


def _plant(params: RunConfig) -> tuple[TetherConfig, float, float]:
    """(config, omega, k_rho) where C = k_rho * rho / l (Eq. 2 by :func:`physics.drag_parameter`)."""
    cfg = TetherConfig.from_params(params)
    k_rho = float(drag_parameter(cfg.drag_coefficient * cfg.area_m2 / cfg.mass_kg, 1.0, cfg.orbit_radius_m))
    return cfg, cfg.omega_rad_s, k_rho


@dataclass(frozen=True)
class ReelLimits:
    """The hard limits every command is clipped to (schema ``controller_*`` parameters)."""

    max_rate_m_s: float
    min_length_m: float
    max_length_m: float
    max_drag_parameter: float
    rho_guard_kg_m3: float
    """Density of the C_i guard (the top of the band the law must expect)."""
    k_rho: float
    """C l / rho = C_D A R^2 / (2 m), m^4/kg: C_i = k_rho rho / l (Eq. 2)."""
    dt_s: float
    """Longest step, s: a rate held this long must keep the length within the limits."""

    @classmethod
    def from_params(cls, p: RunConfig) -> ReelLimits:
        """The limits of the run configuration ``p``; ParameterError when they contradict each other."""
        if not p.controller_min_length_m < p.controller_max_length_m:
            raise ParameterError("controller_min_length_m", f"must be < controller_max_length_m "
                                 f"({p['controller_max_length_m']:g} m), got {p['controller_min_length_m']:g} m")
        if not p.controller_rho_min_kg_m3 <= p.controller_rho_max_kg_m3:
            raise ParameterError("controller_rho_min_kg_m3", f"must be <= controller_rho_max_kg_m3 "
                                 f"({p['controller_rho_max_kg_m3']:g}), got {p['controller_rho_min_kg_m3']:g}")
        cfg, om, k_rho = _plant(p)
        return cls(p.controller_max_reel_rate_m_s, p.controller_min_length_m, p.controller_max_length_m,
                   p.controller_max_drag_parameter, p.controller_rho_max_kg_m3, k_rho,
                   math.radians(p.step_deg) / om)

    def drag_parameter(self, rho: float, length_m: float) -> float:
        """C_i of Eq. (2) at density ``rho`` and length ``length_m``."""
        return self.k_rho * rho / length_m

    def guard_length_m(self, rho: float | None = None) -> float:
        """Shortest length allowed by the C_i guard: C_i(rho, l) = max_drag_parameter."""
        rho = self.rho_guard_kg_m3 if rho is None else max(rho, self.rho_guard_kg_m3)
        return self.k_rho * rho / self.max_drag_parameter

    def clip(self, rate_m_s: float, length_m: float, rho_guard: float | None = None) -> float:
        """``rate_m_s`` within the limits at length ``length_m``; NaN/inf commands hold (0).

        A conflict (the C_i guard asks for more than ``max_length_m``) holds the reel: it never shortens
        into C_i >= max_drag_parameter and never deploys beyond the tether it has.
        """
        if not math.isfinite(rate_m_s):
            rate_m_s = 0.0
        lo_len = max(self.min_length_m, self.guard_length_m(rho_guard))
        u_lo = min(self.max_rate_m_s, max(-self.max_rate_m_s, (lo_len - length_m) / self.dt_s))
        u_hi = max(-self.max_rate_m_s, min(self.max_rate_m_s, (self.max_length_m - length_m) / self.dt_s))
        if u_lo > u_hi:
            return 0.0 if u_lo > 0.0 >= u_hi or u_hi < 0.0 < u_lo else min(u_lo, u_hi)
        return min(max(rate_m_s, u_lo), u_hi)


class DensityEstimator:
    """The density of the last step, from the two states that bound it (the controller knows all but rho).

    Integrating (C1) over the step, theta'_b - theta'_a = int [C cos theta - 3/2 sin 2 theta - 2 (l'/l)(1 + theta')]
    with C = k_rho rho / l; with the trapezoidal rule on the two end states (error O(h^3)) rho is the one
    unknown and enters linearly.  The reel rate of the step is (l_b - l_a) / h (the length is linear in Psi over a
    held step).  Relative accuracy ~2e-4 at 2 deg steps (test_control.py).
    """

    def __init__(self, k_rho: float, omega: float):
        self.k_rho = k_rho
        self.omega = omega
        self.prev: tuple[float, float, float, float, float] | None = None

    def reset(self) -> None:
        """Forget the previous sample."""
        self.prev = None

    def update(self, psi: float, theta: float, theta_prime: float, length_m: float) -> float | None:
        """Record this state; the density of the step that ended here (None: no step yet)."""
        est = None
        if self.prev is not None:
            pa, tha, wa, la, ua = self.prev
            h = psi - pa
            if h > 0:
                # dl/dPsi over the step from the two lengths (the rate actually held, even when the simulator
                # clipped the command at its length limits or held an older one)
                lp = (length_m - la) / h
                f_a = 1.5 * math.sin(2 * tha) + 2.0 * lp / la * (1.0 + wa)
                f_b = 1.5 * math.sin(2 * theta) + 2.0 * lp / length_m * (1.0 + theta_prime)
                g = 0.5 * h * self.k_rho * (math.cos(tha) / la + math.cos(theta) / length_m)
                if g > 0:
                    est = ((theta_prime - wa) + 0.5 * h * (f_a + f_b)) / g
        self.prev = (psi, theta, theta_prime, length_m, 0.0)
        return est

    def hold(self, rate_m_s: float) -> None:
        """The reel rate held over the step that starts at the last recorded state."""
        if self.prev is not None:
            self.prev = self.prev[:4] + (rate_m_s,)


class ControlLaw:
    """Base of the laws: limits, the plant constants, and the per-run memory."""

    name = "base"
    FILTER_DENSITY = False
    """Behind a sensor and filter, take the density from the filter (:attr:`filter_density`), not from the step."""

    def __init__(self, params: RunConfig | Mapping[str, Any]):
        self.params = RunConfig.from_mapping(params)
        self.limits = ReelLimits.from_params(self.params)
        self.config, self.omega, self.k_rho = _plant(self.params)
        # the orbit geometry of the run (the paper's, or an inclined orbit / conical shadow): switch times
        self.geometry, psi0, psi_end = run_span(self.params)
        self.switches = np.asarray(self.geometry.switches(psi0 - 2.0 * math.pi, psi_end + 4.0 * math.pi), float)
        # day flag of every arc between switches (arc i ends at switches[i]), by the lit fraction at its middle
        edges = np.concatenate([[self.switches[0] - 1.0] if self.switches.size else [psi0 - 1.0], self.switches,
                                [self.switches[-1] + 1.0] if self.switches.size else [psi0 + 1.0]])
        self._arc_day_list = [bool(x) for x in np.asarray(self.geometry.lit_fraction(0.5 * (edges[:-1] + edges[1:])),
                                                             float) > 0.5]
        self._switch_list = [float(x) for x in self.switches]  # bisect on a list: the per-step lookups are cheap
        # the simulator's step schedule: the law counts preview steps on it, and a Psi rebuilt from a ROS stamp
        # snaps to it
        self.grid: Schedule = run_schedule(self.params, self.config, self.geometry, psi0, psi_end)
        self.psi_start = self.grid.psi_start
        self.step_rad = self.grid.step_rad
        self.estimator = DensityEstimator(self.k_rho, self.omega)
        self.reset()

    def reset(self) -> None:
        """Forget the run (density estimates, previous state)."""
        self.estimator.reset()
        self.rho_hat: dict[bool, float] = {}
        self.rho_last: float | None = None
        # per arc type: the mean estimate of the last completed arc (or the first estimate of one in progress)
        self.rho_arc: dict[bool, float] = {}
        self._arc_estimates: list[float] = []
        self.rho_open: dict[bool, float] = {}
        self.rho_spread: dict[bool, float] = {}  # (max - min) / mean of the estimates of the last arc of a type
        self._prev_day: bool | None = None
        self.last_command_m_s = 0.0
        self.filter_density: float | None = None
        """The density a filter estimated for this call (kg/m^3, NaN: none yet), set by the caller before each call
        in place of :class:`DensityEstimator`'s (:class:`~tether_sim.control.sensing.SensedLaw`); None: the step's."""

    def arc_spread(self) -> float:
        """(max - min) / mean of the density estimates of the arc in progress (0 with fewer than two)."""
        e = self._arc_estimates
        if len(e) < 2:
            return 0.0
        return (max(e) - min(e)) * len(e) / math.fsum(e)

    def is_day(self, psi: float) -> bool:
        """Day arc for a step starting at ``psi``, from the orbit geometry (Fig. 2; lit fraction > 1/2)."""
        return bool(self._arc_day_list[bisect.bisect_right(self._switch_list, psi + SNAP)])

    def steps_to(self, psi: float, target: float) -> int:
        """Schedule steps from ``psi`` to ``target`` (see :meth:`Schedule.steps_to`)."""
        return self.grid.steps_to(psi, target)

    def snap_psi(self, psi: float) -> float:
        """``psi`` snapped onto the schedule (see :meth:`Schedule.snap`)."""
        return self.grid.snap(psi)

    def next_switches(self, psi: float) -> tuple[float, float]:
        """The next two shadow switches after ``psi`` (rad; inf when the orbit has none left)."""
        sw = self._switch_list
        i = bisect.bisect_right(sw, psi + SNAP)
        return (sw[i] if i < len(sw) else math.inf), (sw[i + 1] if i + 1 < len(sw) else math.inf)

    def rho_guard(self) -> float:
        """Density of the C_i guard: the band's top, or the densest estimate when that is denser."""
        seen = [r for r in self.rho_hat.values() if math.isfinite(r)]
        return max([self.limits.rho_guard_kg_m3] + seen)

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """The law's command before the limits, m/s."""
        raise NotImplementedError

    def __call__(self, state: StateLike) -> float:
        """The reel-rate command for ``state`` within the limits, m/s."""
        theta_prime = state.theta_rate_rad_s / self.omega
        est = self.estimator.update(state.psi_rad, state.theta_rad, theta_prime, state.length_m)
        if self.filter_density is not None:  # a filter's density replaces the step's (NaN: none usable yet)
            est = self.filter_density
        if est is not None and self._prev_day is not None and math.isfinite(est) and est > 0:
            self.rho_hat[self._prev_day] = est
            self.rho_last = est
            if not self._arc_estimates:
                self.rho_open[self._prev_day] = est  # the first estimate of the arc in progress
            self._arc_estimates.append(est)
            self.rho_arc.setdefault(self._prev_day, est)
        day = self.is_day(state.psi_rad)
        if self._prev_day is not None and day != self._prev_day and self._arc_estimates:
            self.rho_arc[self._prev_day] = math.fsum(self._arc_estimates) / len(self._arc_estimates)
            self.rho_spread[self._prev_day] = self.arc_spread()
            self._arc_estimates = []
        u = self.limits.clip(self.raw_rate(state, theta_prime, day), state.length_m, self.rho_guard())
        self._prev_day = day
        self.last_command_m_s = u
        self.estimator.hold(u)
        return u


class RuppLaw(ControlLaw):
    """Classical Rupp-type reel-rate law: hold the length, damp the libration rate.

    The reel-rate form of Rupp's length-feedback law (deploy/retrieve toward a
    reference length l_ref, Rupp 1975) with the classical libration-rate
    damping term of the stationkeeping dampers (reel out while theta grows:
    the Coriolis term of (C1) then opposes the motion)::

        l'/l = k_rate theta' - k_len ln(l / l_ref),     dl/dt = omega l (l'/l)

    k_rate = 2 zeta p_0 / 2 gives the fixed-length libration a damping ratio
    zeta = 0.7 at the initial arc's p_0 (Eq. 6); k_len = 0.05 per radian
    (a length time constant of ~3 orbits, slow beside the libration).  It
    regulates the length, so the angle settles at each arc's theta_0i (Eq. 4):
    the day/night step of theta_0 remains.
    """

    name = "rupp"
    ZETA = 0.7
    K_LEN = 0.05

    def __init__(self, params: Mapping[str, Any]):
        super().__init__(params)
        p = self.params
        self.l_ref = p.tether_length_m if math.isnan(p.controller_length_ref_m) else p.controller_length_ref_m
        c0 = self.config.drag_parameter(p.rho_day_kg_m3)
        p0 = math.sqrt(max(3.0 - c0 * c0 / 3.0, 1e-6))
        self.k_rate = self.ZETA * p0  # theta'' + 2 k_rate theta' + p0^2 theta: zeta = k_rate / p0

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """Rupp's rate law before the limits, m/s."""
        lam_rate = self.k_rate * theta_prime - self.K_LEN * math.log(state.length_m / self.l_ref)
        return lam_rate * self.omega * state.length_m
