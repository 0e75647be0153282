"""Reel-rate control laws: the classical Rupp-type law and the robust worst-case design (no ROS).

A law is a callable ``law(state) -> dl/dt`` (m/s) taking the state at the
START of a step (:class:`tether_sim.core.results.State`, or anything with its
attribute names) and returning the reel rate held over that step, as
:meth:`Simulation.run(controller=...) <tether_sim.core.simulation.Simulation.run>`
and the ``controller`` node call it.  Laws keep memory between calls (the
density estimate and the preview); :meth:`ControlLaw.reset` starts over.

Every command goes through :class:`ReelLimits` last: the reel rate within
``controller_max_reel_rate_m_s``, the length within
``[controller_min_length_m, controller_max_length_m]`` at the end of the step,
and never a shortening below the length where C_i reaches
``controller_max_drag_parameter`` (< 3) for the densest air the law must
expect (the top of its density band, or a denser estimate).
"""

from __future__ import annotations

import bisect
import functools
import math
from dataclasses import dataclass
from typing import Any, Mapping, Protocol

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.core.density import run_span
from tether_sim.core.physics import SNAP, TetherConfig, drag_parameter
from tether_sim.core.schedule import Schedule, run_schedule, steps_in
from tether_sim.errors import ParameterError
from tether_sim.control.hinf import HinfResult, hinf_state_feedback
from tether_sim.control.model import DesignModel
from tether_sim.control.periodic import PeriodicOrbit, periodic_optimum

__all__ = ["StateLike", "ReelLimits", "DensityEstimator", "ControlLaw", "RuppLaw", "RobustLaw", "robust_design",
           "RobustDesign"]


class StateLike(Protocol):
    # read-only members, so that a frozen State (or any object with these attributes) conforms
    @property
    def psi_rad(self) -> float: ...
    @property
    def theta_rad(self) -> float: ...
    @property
    def theta_rate_rad_s(self) -> float: ...
    @property
    def length_m(self) -> float: ...
    @property
    def length_rate_m_s(self) -> float: ...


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
        theta_prime = state.theta_rate_rad_s / self.omega
        est = self.estimator.update(state.psi_rad, state.theta_rad, theta_prime, state.length_m)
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
        lam_rate = self.k_rate * theta_prime - self.K_LEN * math.log(state.length_m / self.l_ref)
        return lam_rate * self.omega * state.length_m


@dataclass(frozen=True)
class RobustDesign:
    """The robust H-infinity state feedback of (C3) and what certifies it."""

    model: DesignModel
    rho_nominal_kg_m3: float
    length_ref_m: float
    result: HinfResult
    gamma_min: float
    epsilon: float
    uncertainty_gains: np.ndarray
    region: tuple[float, float, float, float]

    @property
    def gain(self) -> np.ndarray:
        return np.asarray(self.result.gain[0])


# Weights of the performance output z = (Q_ANGLE delta, Q_RATE theta', Q_LENGTH lam, R_REEL v): the length is
# almost free (it has to follow the density); the reel rate costs 1 per tether length per radian (v ~ 0.17 at
# 0.2 m/s and 1 km).  Q_ANGLE and GAMMA_MARGIN were chosen on the worst case (docs/control.md,
# tuning): a stiffer angle weight saturates the reel and, at Q_ANGLE = 30, crosses the horizontal at the
# band's corner; 2 with the gain at twice the optimal gamma gives the smallest worst-case swings.
Q_ANGLE, Q_RATE, Q_LENGTH, R_REEL = 2.0, 1.0, 0.01, 1.0
# Region over which the linearisation error Delta_1 is bounded (|delta|, |theta'|, |w - lam| rad or 1, |v|):
REGION = (0.1, 0.1, 0.25, 0.17)
GAMMA_MARGIN = 2.0
# The periodic schedule (P1) is tracked once both arc densities are estimated and their step |ln(rho_d/rho_n)|
# is at least SCHEDULE_MIN_STEP, while every arc measured varied by at most SCHEDULE_MAX_SPREAD (relative
# max - min: the two-level density (P1) assumes); it is solved again when an estimate moves by > SCHEDULE_TOL.
SCHEDULE_MIN_STEP = 0.1
SCHEDULE_TOL = 0.01
SCHEDULE_MAX_SPREAD = 0.05
# (P1)'s band |theta - theta_r| <= SCHEDULE_BAND x REGION[0]: within the region by a margin, since a schedule is
# kept only inside the region and the optimum of a dense pair lies on the band's edge
SCHEDULE_BAND = 0.95
# The tracking feedback is the H-infinity gain times TRACK_GAIN: the schedule already uses the whole rate, so the
# full gain saturates; on the band's corners (8 orbits) 0.2 / 0.35 / 0.5 / 1 / 2 gave 5.5 / 4.1 / 4.5 / 5.0 / 5.3
# deg (day thin) and 3.3 / 2.7 / 2.5 / 2.5 / 2.5 deg (day dense) peak to peak after orbit 2.
TRACK_GAIN = 0.5


@functools.lru_cache(maxsize=32)
def robust_design(theta_r_rad: float, h_rad: float, k_rho: float, rho_nominal: float,
                  region: tuple[float, float, float, float] = REGION) -> RobustDesign:
    """Robust H-infinity state feedback for (C3) with the norm-bounded Delta_1 (the worst-case frame).

    Delta_1 enters theta'' through B_x with |Delta_1| <= |eta|, eta = 2 diag(f) (delta, theta', w - lam, v)
    (:meth:`DesignModel.uncertainty_bound` on ``region``; the factor 2 turns the sum of four terms into a
    2-norm bound).  With the scaling epsilon, the robust problem becomes a standard one: inputs (w, zeta),
    Delta_1 = epsilon zeta; outputs (z, (gamma/epsilon) eta).  If that scaled closed loop has
    ||T||_inf < gamma then ||z|| < gamma ||w|| for EVERY Delta_1 with |Delta_1| <= |eta| (small gain:
    gamma^2 ||zeta||^2 <= ||(gamma/epsilon) eta||^2 cancels).  gamma is minimised over epsilon on a grid and
    bisection; the gain is synthesised at GAMMA_MARGIN times the smallest gamma (less aggressive).
    """
    m = DesignModel(theta_r_rad, h_rad)
    a, bu, bw, bx = m.discrete()
    f = m.uncertainty_bound(*region)
    cz = np.array([[Q_ANGLE, 0, 0], [0, Q_RATE, 0], [0, 0, Q_LENGTH], [0, 0, 0]], dtype=float)
    dz = np.array([[0.0], [0.0], [0.0], [R_REEL]])
    ce = 2.0 * np.array([[f[0], 0, 0], [0, f[1], 0], [0, 0, -f[2]], [0, 0, 0]])
    de_w = 2.0 * np.array([[0.0], [0.0], [f[2]], [0.0]])
    de_u = 2.0 * np.array([[0.0], [0.0], [0.0], [f[3]]])

    def solve(gamma: float, eps: float) -> HinfResult | None:
        s = gamma / eps
        c1 = np.vstack([cz, s * ce])
        d11 = np.vstack([np.zeros((4, 2)), np.hstack([s * de_w, np.zeros((4, 1))])])
        d12 = np.vstack([dz, s * de_u])
        b1 = np.hstack([bw, eps * bx])
        return hinf_state_feedback(a, b1, bu, c1, d11, d12, gamma)

    best: tuple[float, float] | None = None
    for eps in np.geomspace(0.1, 30.0, 16):
        lo, hi = 1e-2, 1e3
        if solve(hi, eps) is None:
            continue
        while hi / lo > 1.005:
            mid = math.sqrt(lo * hi)
            if solve(mid, eps) is None:
                lo = mid
            else:
                hi = mid
        if best is None or hi < best[0]:
            best = (hi, float(eps))
    if best is None:
        raise ParameterError("controller_theta_ref_deg", f"no robust H-infinity state feedback exists at theta_r = "
                             f"{math.degrees(theta_r_rad):.2f} deg for the uncertainty region {region}")
    gamma_min, eps = best
    res = solve(GAMMA_MARGIN * gamma_min, eps)
    assert res is not None  # feasible at gamma_min, so at every larger gamma
    l_ref = k_rho * rho_nominal / m.c_ref
    return RobustDesign(m, rho_nominal, l_ref, res, gamma_min, eps, f, region)


class RobustLaw(ControlLaw):
    """Robust worst-case design: H-infinity state feedback of (C3) plus day/night preview.

    Feedback: v = K (theta - theta_r, theta', ln(l / l_r)) with K of :func:`robust_design`, so theta is
    held at theta_r and the length follows the density (l = k_rho rho / (3 sin theta_r)), whatever the
    density in the band; the C_i at equilibrium is 3 sin theta_r < 3 by construction.

    Preview: the switch times are known from the orbit geometry, and the density of each arc is
    measured after its first step (:class:`DensityEstimator`) and remembered for the next orbit.  The
    future disturbance w_{k+j} (the remembered density of the arc step k+j falls in) enters as the
    preview feedforward of the game solution (the known part of the disturbance treated as known):

        v_ff = -(R + B_u' X B_u)^-1 B_u' sum_j (A_cl')^j X B_w w_{k+j},  A_cl = A + B_u K   (H3)

    over ``PREVIEW_STEPS`` steps (one orbit).  An arc never seen yet is assumed to keep the last estimate.

    Periodic schedule: once a day and a night arc are measured, two-level (each within SCHEDULE_MAX_SPREAD)
    and a step of at least SCHEDULE_MIN_STEP apart, the law tracks the periodic schedule of least libration
    (P1, :mod:`tether_sim.control.periodic`) for those densities instead of (H3): the schedule's rate plus
    TRACK_GAIN times the feedback on the deviation from the schedule's state at the same point of the arc.
    """

    name = "robust"
    PREVIEW_STEPS = 180

    def __init__(self, params: Mapping[str, Any]):
        super().__init__(params)
        p = self.params
        lim = self.limits
        rho_min, rho_max = p.controller_rho_min_kg_m3, p.controller_rho_max_kg_m3
        self.rho_nominal = math.sqrt(rho_min * rho_max)
        if math.isnan(p.controller_theta_ref_deg):
            # the largest angle whose length at the thinnest air of the band still satisfies the C_i guard
            # at its densest: l(rho_min) = k rho_min / (3 sin theta_r) >= k rho_max / C_max
            s = lim.max_drag_parameter * rho_min / (3.0 * rho_max)
            theta_r = math.asin(min(s, 0.99))
        else:
            theta_r = math.radians(p.controller_theta_ref_deg)
            if not 0.0 < theta_r < math.asin(lim.max_drag_parameter / 3.0):
                top = math.degrees(math.asin(lim.max_drag_parameter / 3.0))
                raise ParameterError("controller_theta_ref_deg", f"must be in (0, {top:.2f}) deg (C_r = 3 sin "
                                     "theta_r below controller_max_drag_parameter), got "
                                     f"{p['controller_theta_ref_deg']:g}")
        self.preview = bool(p.controller_preview)
        self.periodic = self.preview and bool(p.controller_periodic)
        self.design = robust_design(theta_r, self.step_rad, self.k_rho, self.rho_nominal)
        d = self.design
        a, bu, bw, _ = d.model.discrete()
        x = d.result.riccati
        k = d.result.gain
        self._k = d.gain
        a_cl = a + bu @ k
        r_eff = float((R_REEL**2 + bu.T @ x @ bu)[0, 0])
        # cumulative preview weights: G[n] = -(R + B'XB)^-1 B' sum_{j<n} (A_cl')^j X B_w
        g = np.zeros(self.PREVIEW_STEPS + 1)
        vec = (x @ bw)[:, 0]
        m = np.eye(3)
        for n in range(self.PREVIEW_STEPS):
            g[n + 1] = g[n] - float(bu[:, 0] @ (m @ vec)) / r_eff
            m = a_cl.T @ m
        self._g = g
        self.theta_r = theta_r
        self.l_ref = d.length_ref_m

    def reset(self) -> None:
        super().reset()
        self.schedule: PeriodicOrbit | None = None
        self._schedule_key: tuple[float, float, int, int] | None = None
        self.schedule_solves = 0

    def _arcs(self, psi: float) -> tuple[bool, float, float, float] | None:
        """(day, fraction of the arc done, day arc, night arc) at ``psi``; None without a switch ahead and behind."""
        sw = self._switch_list
        i = bisect.bisect_right(sw, psi + SNAP)
        if i < 1 or i + 1 >= len(sw):
            return None
        a, b, c = sw[i - 1], sw[i], sw[i + 1]
        day = self.is_day(psi)
        frac = (psi - a) / (b - a)
        return (day, frac, b - a, c - b) if day else (day, frac, c - b, b - a)

    def periodic_schedule(self, psi: float) -> PeriodicOrbit | None:
        """The periodic schedule (P1) for the arc densities, solved again when they move by > SCHEDULE_TOL.

        The densities are the mean estimates of the last completed day and night arcs (:attr:`rho_arc`; the
        first estimate of an arc type before one has completed), so a density that varies along the track
        (NRLMSIS) is tracked in its arc means, and a constant pair gives one solve per run; for the arc in
        progress its own first estimate (:attr:`rho_open`) replaces the last mean once it exists, so a density
        that changed since the last orbit is planned for within a step (on one worst history found this
        took the law from 32.5 to 23.1 deg, the (H3) law's 22.4).

        None before both arcs have an estimate, while an arc is not two-level, when the day/night step is
        below SCHEDULE_MIN_STEP (the (H3) preview alone is then within a degree), on an orbit without shadow,
        or when (P1) found no schedule inside the region (:meth:`solve_schedule`).
        """
        return self._schedule_at(self._arcs(psi))

    def _schedule_at(self, arcs: tuple[bool, float, float, float] | None) -> PeriodicOrbit | None:
        """:meth:`periodic_schedule` from the arcs of :meth:`_arcs` (the caller has them already)."""
        if not self.periodic or arcs is None or True not in self.rho_arc or False not in self.rho_arc:
            return None
        # (P1) holds the density constant on each arc: only when the arcs measured so far were (NRLMSIS along
        # the track varies by ~20 % within an arc; a two-level model or a density history by ~1e-3)
        if not self.rho_spread or max([*self.rho_spread.values(), self.arc_spread()]) > SCHEDULE_MAX_SPREAD:
            return None
        rho_d, rho_n = self.rho_arc[True], self.rho_arc[False]
        day_now = arcs[0]
        if day_now in self.rho_open and self._arc_estimates:  # this arc's own opening estimate, once it has one
            rho_d, rho_n = (self.rho_open[True], rho_n) if day_now else (rho_d, self.rho_open[False])
        if abs(math.log(rho_d / rho_n)) < SCHEDULE_MIN_STEP:
            return None
        _, _, day_arc, night_arc = arcs
        key = (rho_d, rho_n, steps_in(day_arc, self.step_rad), steps_in(night_arc, self.step_rad))
        old = self._schedule_key
        if old is not None and old[2:] == key[2:] and all(abs(x / y - 1.0) < SCHEDULE_TOL
                                                          for x, y in zip(key[:2], old[:2])):
            return self.schedule
        self.schedule = self.solve_schedule(rho_d, rho_n, day_arc, night_arc, start=self.schedule)
        self._schedule_key = key
        self.schedule_solves += 1
        return self.schedule

    def solve_schedule(self, rho_day: float, rho_night: float, day_arc_rad: float, night_arc_rad: float,
                       start: PeriodicOrbit | None = None) -> PeriodicOrbit | None:
        """(P1) within this law's limits (rate, length, the C_i guard) about theta_r; None outside the region.

        The schedule is kept only inside the region where Delta_1 is bounded (REGION: |theta - theta_r| <=
        0.1 rad), where the tracking feedback is the certified design; the band of (P1) is a penalty, so a
        schedule can leave it.
        """
        lim = self.limits
        region = self.design.region[0]
        band = SCHEDULE_BAND * region  # inside the region: an optimum pressed against the band's edge is kept
        sched = periodic_optimum(
            self.k_rho, self.omega, rho_day, rho_night, day_arc_rad, night_arc_rad, self.step_rad,
            lim.max_rate_m_s, max(lim.min_length_m, lim.guard_length_m(self.rho_guard())), lim.max_length_m,
            self.theta_r, start=start, theta_band_rad=(self.theta_r - band, self.theta_r + band))
        if sched is not None and not np.max(np.abs(sched.x[:, 0] - self.theta_r)) <= region:
            return None
        return sched

    def feedforward(self, psi: float, day: bool) -> float:
        """v_ff of (H3) from the remembered arc densities (0 before any estimate)."""
        if not self.preview or self.rho_last is None:
            return 0.0
        # this arc: its estimate (updated from the step just ended, or remembered from the last orbit)
        cur = self.rho_hat.get(day, self.rho_last)
        nxt = self.rho_hat.get(not day, cur)
        n = self.PREVIEW_STEPS
        s1, s2 = self.next_switches(psi)
        n1 = min(self.steps_to(psi, s1), n) if math.isfinite(s1) else n
        n2 = min(n1 + steps_in(s2 - s1, self.step_rad), n) if math.isfinite(s2) else n
        g = self._g
        w_cur = math.log(cur / self.rho_nominal)
        w_nxt = math.log(nxt / self.rho_nominal)
        return float(w_cur * (g[n1] - g[0]) + w_nxt * (g[n2] - g[n1]) + w_cur * (g[n] - g[n2]))

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        arcs = self._arcs(state.psi_rad)
        sched = self._schedule_at(arcs)
        if sched is not None and arcs is not None:
            # track (P1): its rate plus the feedback on the deviation from its state at this point of the arc
            j = sched.index(arcs[0], arcs[1])
            xr = sched.x[j]
            dx = (state.theta_rad - xr[0], theta_prime - xr[1], math.log(state.length_m) - xr[2])
            v = TRACK_GAIN * float(self._k[0] * dx[0] + self._k[1] * dx[1] + self._k[2] * dx[2])
            return float(sched.u_m_s[j]) + v * self.omega * state.length_m
        x = (state.theta_rad - self.theta_r, theta_prime, math.log(state.length_m / self.l_ref))
        v = float(self._k[0] * x[0] + self._k[1] * x[1] + self._k[2] * x[2]) + self.feedforward(state.psi_rad, day)
        return v * self.omega * state.length_m
