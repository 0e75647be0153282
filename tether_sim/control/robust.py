"""The robust worst-case reel-rate law: H-infinity state feedback of (C3), day/night preview (H3) and the
periodic schedule (P1) it tracks once both arcs are measured (no ROS).

The law's interface, limits and density estimate are those of :mod:`tether_sim.control.laws`.
"""

from __future__ import annotations

import bisect
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from tether_sim.control.hinf import HinfResult, hinf_state_feedback
from tether_sim.control.laws import ControlLaw, StateLike
from tether_sim.control.model import DesignModel
from tether_sim.control.periodic import PeriodicOrbit, periodic_optimum
from tether_sim.core.physics import SNAP
from tether_sim.core.reel import ReelActuator
from tether_sim.core.schedule import steps_in
from tether_sim.errors import ParameterError

__all__ = ["RobustDesign", "RobustLaw", "robust_design"]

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
        """The feedback gain K of (H2) as one row (one reel-rate input)."""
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
    """Robust H-infinity state feedback for (C3) with the norm-bounded Delta_1 (:func:`robust_synthesis`).

    The synthesis is dimensionless (theta_r, the step and the region); k_rho and the nominal density give
    the reference length l_r = k_rho rho_nominal / C_r only, so laws of other design models share one synthesis.
    """
    m, res, gamma_min, eps, f = robust_synthesis(theta_r_rad, h_rad, region)
    l_ref = k_rho * rho_nominal / m.c_ref
    return RobustDesign(m, rho_nominal, l_ref, res, gamma_min, eps, f, region)


@functools.lru_cache(maxsize=32)
def robust_synthesis(theta_r_rad: float, h_rad: float, region: tuple[float, float, float, float] = REGION
                     ) -> tuple[DesignModel, HinfResult, float, float, np.ndarray]:
    """Robust H-infinity state feedback for (C3) with the norm-bounded Delta_1 (the worst-case frame).

    Delta_1 enters theta'' through B_x with |Delta_1| <= |eta|, eta = 2 diag(f) (delta, theta', w - lam, v)
    (:meth:`DesignModel.uncertainty_bound` on ``region``; the factor 2 turns the sum of four terms into a
    2-norm bound).  With the scaling epsilon, the robust problem becomes a standard one: inputs (w, zeta),
    Delta_1 = epsilon zeta; outputs (z, (gamma/epsilon) eta).  If that scaled closed loop has
    ||T||_inf < gamma then ||z|| < gamma ||w|| for EVERY Delta_1 with |Delta_1| <= |eta| (small gain:
    gamma^2 ||zeta||^2 <= ||(gamma/epsilon) eta||^2 cancels).  gamma is minimised over epsilon on a grid and
    bisection; the gain is synthesised at GAMMA_MARGIN times the smallest gamma (less aggressive).
    Returns (design model, synthesis at GAMMA_MARGIN gamma_min, gamma_min, epsilon, uncertainty gains f).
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
    return m, res, gamma_min, eps, f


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
        """Start over: no density estimates, no periodic schedule."""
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
        rho_d, rho_n = self.schedule_densities(arcs[0])
        if abs(math.log(rho_d / rho_n)) < self.schedule_min_step():
            return None
        _, _, day_arc, night_arc = arcs
        key = (rho_d, rho_n, steps_in(day_arc, self.step_rad), steps_in(night_arc, self.step_rad))
        old = self._schedule_key
        if old is not None and old[2:] == key[2:] and all(abs(x / y - 1.0) < self.schedule_tol()
                                                          for x, y in zip(key[:2], old[:2])):
            return self.schedule
        self.schedule = self.solve_schedule(rho_d, rho_n, day_arc, night_arc, start=self.schedule)
        self._schedule_key = key
        self.schedule_solves += 1
        return self.schedule

    def schedule_densities(self, day_now: bool) -> tuple[float, float]:
        """(day, night) densities (P1) is solved for: the last completed arcs' means, the arc in progress's own
        opening estimate in place of its type's once it has one."""
        rho_d, rho_n = self.rho_arc[True], self.rho_arc[False]
        if day_now in self.rho_open and self._arc_estimates:  # this arc's own opening estimate, once it has one
            rho_d, rho_n = (self.rho_open[True], rho_n) if day_now else (rho_d, self.rho_open[False])
        return rho_d, rho_n

    def schedule_tol(self) -> float:
        """Relative move of a density estimate that solves (P1) again: SCHEDULE_TOL."""
        return SCHEDULE_TOL

    def schedule_min_step(self) -> float:
        """The least |ln(rho_d / rho_n)| for which (P1) is tracked: SCHEDULE_MIN_STEP."""
        return SCHEDULE_MIN_STEP

    def schedule_min_length_m(self) -> float:
        """Shortest length (P1) plans for: the length limit, or the C_i guard's length at :meth:`rho_guard`, m."""
        lim = self.limits
        return max(lim.min_length_m, lim.guard_length_m(self.rho_guard()))

    def schedule_reel(self) -> ReelActuator | None:
        """The reel (R1) that (P1) plans through: None, an ideal reel (the command is the rate)."""
        return None

    def solve_schedule(self, rho_day: float, rho_night: float, day_arc_rad: float, night_arc_rad: float,
                       start: PeriodicOrbit | None = None) -> PeriodicOrbit | None:
        """(P1) within this law's limits (rate, length, the C_i guard) about theta_r; None outside the region.

        The schedule is kept only inside the region where Delta_1 is bounded (REGION: |theta - theta_r| <=
        0.1 rad), where the tracking feedback is the certified design; the band of (P1) is a penalty, so a
        schedule can leave it.  With a reel to plan through (:meth:`schedule_reel`) the ideal reel's schedule is
        solved first and then refined through the reel from it (the reversals cost little travel, so it is a start
        near the optimum; from the equilibrium guess the SLP through the reel missed schedules the ideal one
        finds); the ideal one is kept when the refinement finds none.
        """
        lim = self.limits
        region = self.design.region[0]
        band = SCHEDULE_BAND * region  # inside the region: an optimum pressed against the band's edge is kept

        def solve(first: PeriodicOrbit | None, reel: ReelActuator | None) -> PeriodicOrbit | None:
            sched = periodic_optimum(
                self.k_rho, self.omega, rho_day, rho_night, day_arc_rad, night_arc_rad, self.step_rad,
                lim.max_rate_m_s, self.schedule_min_length_m(), lim.max_length_m,
                self.theta_r, start=first, theta_band_rad=(self.theta_r - band, self.theta_r + band), reel=reel)
            if sched is not None and not np.max(np.abs(sched.x[:, 0] - self.theta_r)) <= region:
                return None
            return sched

        ideal = solve(start, None)
        reel = self.schedule_reel()
        if ideal is None or reel is None:
            return ideal
        lagged = solve(ideal, reel)
        return ideal if lagged is None else lagged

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

    def track(self, state: StateLike, theta_prime: float, x_ref: np.ndarray, feedforward_m_s: float) -> float:
        """The rate that tracks a reference: ``feedforward_m_s`` plus TRACK_GAIN times the feedback on the deviation
        from ``x_ref`` = (theta, theta', ln l) at this step, m/s."""
        dx = (state.theta_rad - x_ref[0], theta_prime - x_ref[1], math.log(state.length_m) - x_ref[2])
        v = TRACK_GAIN * float(self._k[0] * dx[0] + self._k[1] * dx[1] + self._k[2] * dx[2])
        return feedforward_m_s + v * self.omega * state.length_m

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """The (H3) rate before the limits, m/s: the schedule of (P1) plus feedback, or the feedback alone."""
        arcs = self._arcs(state.psi_rad)
        sched = self._schedule_at(arcs)
        if sched is not None and arcs is not None:
            # track (P1): its rate plus the feedback on the deviation from its state at this point of the arc
            j = sched.index(arcs[0], arcs[1])
            return self.track(state, theta_prime, sched.x[j], float(sched.feedforward_m_s[j]))
        x = (state.theta_rad - self.theta_r, theta_prime, math.log(state.length_m / self.l_ref))
        v = float(self._k[0] * x[0] + self._k[1] * x[1] + self._k[2] * x[2]) + self.feedforward(state.psi_rad, day)
        return v * self.omega * state.length_m
