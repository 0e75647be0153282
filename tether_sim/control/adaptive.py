"""The robust law with its design band re-centred on the measured drag (no ROS): ``controller: adaptive``.

Only the product C_D A / m x rho is observable from the libration: a design model whose C_D or m is wrong by
20 % sees the plant's density scaled by (C_D / m)_plant / (C_D / m)_design, and a density level 30 % off the
band looks the same.  The robust law of :mod:`tether_sim.control.robust` assumes that scaled density inside
its band [rho_min, rho_max]; outside it (0.53 to 1.88e-9 kg/m^3 in the realistic grid against 0.8 to
1.25e-9) its length reference l_r and its C_i guard sit at the wrong density, and the law either cannot
shorten to the length thin air needs (the guard of the band's top holds it) or swings about the wrong length.

The adaptive law keeps the synthesis (it is dimensionless: theta_r, the step and the region) and scales the
band by the smallest factor s that puts every density it has measured inside it::

    s = clip(1, max(rho_obs) / rho_max, min(rho_obs) / rho_min)                                       (A1)

(the geometric middle of the two bounds when the measured spread is wider than the band's), so the band
becomes [s rho_min, s rho_max] with the same ratio: theta_r is unchanged, and l_r = k_rho s rho_n / C_r, the
preview's nominal s rho_n and the C_i guard's density s rho_max follow.  While the measured densities lie in
the band, s = 1 and the law is the robust law itself (every result on in-band histories holds).  rho_obs
are the arc densities the law keeps (:attr:`ControlLaw.rho_arc`: the mean of the last completed arc of each
type, the first estimate of one in progress; in a realistic run these come from the EKF's estimated states,
whose drag state kappa is the same product, :mod:`tether_sim.control.estimator`).  s is applied when it
moves by more than SCALE_TOL; the periodic schedule (P1) is then solved again for the new guard.

Behind a filter (``sensing: realistic``) the first steps of each arc have no usable density (its kappa variance,
raised at the switch, is above :data:`~tether_sim.control.sensing.FILTER_DENSITY_RSD`): the filter is still
splitting the density step between kappa and theta', and its theta' is off by up to 0.02 (ten times its
steady error).  Fed back on a saturated arc of (P1), that costs tether travel the schedule has no rate left to
win back.  While it tracks (P1) the law therefore uses for those steps its own prediction from the last state it
used, through the design model (C1) at the arc's schedule density and the reel (R1) driven by its own commands::

    x_{k+1} = F_k(x_k, r_k),  r_k = mean rate of (R1) over step k for the command u_k after u_{k-1}       (A2)

with F_k the step map of (P1) (:func:`~tether_sim.control.periodic.step_state`), for at most PREDICT_MAX_STEPS
steps in a row; the filter's estimate is used again as soon as its density is usable.

Behind a filter the arc densities that (P1) is solved for are arc means of the filter's estimates: those of the first
arcs are 0.1 to 0.5 % off (the filter converging), later ones within about 0.02 % of each other (the sensor's
0.05 deg bias adds about 0.1 % to all of them).  Per arc type the law plans for the average of the
completed arcs whose means agree within ARC_AGREE (a density that moves by more starts the average again)::

    rho_P1 = (1/n) sum_{i<=n} rho_arc,i   over the last n completed arcs of the type that agree            (A3)

and solves (P1) again when that average moves by more than FINE_TOL, for the first FINE_SOLVES solves of a run
(then by the robust law's SCHEDULE_TOL).  A re-solve that finds no schedule keeps the one tracked.  The schedule
sits on the C_i guard's length for part of the orbit; the robust law's guard follows the filter's latest estimate,
whose noise (+-0.2 %) moves the guard's length by metres, so that the feedback cannot shorten to the schedule's
length there.  While (P1) is planned or tracked the guard's density is therefore the schedule's own::

    rho_guard = max(rho_max s, rho_day,P1, rho_night,P1, rho_latest / (1 + GUARD_TOL))                     (A4)

(the latest estimate takes over once it is GUARD_TOL above the plan's).

Onto each new schedule the law enters by the entry plan (E2) of :mod:`tether_sim.control.entry` (two orbits from
the state at the first step it tracks, ending on the schedule), and it follows the plan and then the schedule with
the periodic LQR (T1)/(T2) of :mod:`tether_sim.control.tracking` (its gains along the plan from the schedule's
periodic solution at the plan's end).  The LQR is a design for small deviations: when no entry plan is found the
law keeps the robust law's tracking (TRACK_GAIN times the H-infinity gain of (C3)).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from tether_sim.control.entry import EntryPlan, entry_plan
from tether_sim.control.laws import LawInput, StateLike
from tether_sim.control.periodic import PeriodicOrbit, step_state
from tether_sim.control.robust import SCHEDULE_MIN_STEP, RobustLaw
from tether_sim.control.tracking import periodic_lqr, plan_lqr
from tether_sim.core.reel import ReelActuator
from tether_sim.core.schedule import steps_in

__all__ = ["AdaptiveLaw", "band_scale"]

SCALE_TOL = 0.01
"""Relative change of the band scale s of (A1) below which the law keeps its current scale."""
SCHEDULE_HYSTERESIS = 0.5
"""While the law tracks (P1), it keeps doing so down to this fraction of SCHEDULE_MIN_STEP: filtered arc densities
whose step sits at the threshold would otherwise switch between (P1) and (H3) from arc to arc (a 6 deg
transient each time on the realistic grid)."""
ARC_AGREE = 0.01
"""Completed arcs of a type whose mean densities agree within this (relative) are averaged for (P1) (A3)."""
FINE_TOL = 0.001
"""Relative move of the averaged densities (A3) that solves (P1) again, for the first FINE_SOLVES solves of a run (the
robust law's SCHEDULE_TOL after them): on the realistic grid's worst pair the schedule holds the rate limit for most
of the orbit, and 0.1 to 0.5 % of density error costs 0.1 to 1 deg there."""
FINE_SOLVES = 4
"""Solves of (P1) in a run that use FINE_TOL (each one costs a (P1) solve and an entry plan (E2))."""
GUARD_TOL = 0.01
"""While a schedule is tracked, the C_i guard holds at the densest density it was planned for (A4) until the filter's
latest density estimate is above that by more than this (relative)."""
PREDICT_MAX_STEPS = 30
"""Most steps in a row that the prediction (A2) replaces the filter's estimate (a quarter orbit at 2 deg)."""


def band_scale(rho_obs: list[float], rho_min: float, rho_max: float) -> float:
    """The band scale s of (A1): 1 when ``rho_obs`` fit in [rho_min, rho_max], else the least shift that fits."""
    if not rho_obs:
        return 1.0
    lo, hi = max(rho_obs) / rho_max, min(rho_obs) / rho_min
    if lo > hi:  # wider than the band: centre it on the measured spread
        return math.sqrt(lo * hi)
    return min(max(1.0, lo), hi)


class AdaptiveLaw(RobustLaw):
    """The robust law of (C3)/(H3)/(P1) on the band re-centred by (A1)."""

    name = "adaptive"
    FILTER_DENSITY = True

    def __init__(self, params: Mapping[str, Any]):
        super().__init__(params)
        p = self.params
        self._band = (float(p.controller_rho_min_kg_m3), float(p.controller_rho_max_kg_m3))
        self._base = (self.rho_nominal, self.l_ref, self.limits)

    def reset(self) -> None:
        """Start over: the design band, no density estimates."""
        super().reset()
        if hasattr(self, "_base"):
            self.rescale(1.0)
        self.scale = 1.0
        self._tracking = False
        self._reel = self.schedule_reel()  # a reel of its own at rest: the prediction (A2) drives it
        self._used: tuple[float, tuple[float, float, float], float] | None = None
        self._predicted = 0
        self.predicted_steps = 0
        self.entry: EntryPlan | None = None
        self._gains: tuple[np.ndarray, np.ndarray] | None = None
        self._plan_gains: np.ndarray | None = None
        self._entry_for: object | None = None
        self._plan_rho: tuple[float, float] | None = None
        self._arc_means: dict[bool, list[float]] = {True: [], False: []}

    def rescale(self, scale: float) -> None:
        """Set the band scale s of (A1): l_r, the nominal density and the C_i guard's density follow."""
        rho_n, l_ref, lim = self._base
        self.scale = float(scale)
        self.rho_nominal = rho_n * scale
        self.l_ref = l_ref * scale
        self.limits = dataclasses.replace(lim, rho_guard_kg_m3=self._band[1] * scale)
        self.schedule = None
        self._schedule_key = None

    def schedule_min_step(self) -> float:
        """SCHEDULE_MIN_STEP, and SCHEDULE_HYSTERESIS times it while a schedule is tracked."""
        return SCHEDULE_MIN_STEP * (SCHEDULE_HYSTERESIS if self._tracking else 1.0)

    def rho_guard(self) -> float:
        """Density of the C_i guard (A4): while (P1) is planned or tracked, the densest of the band's top and the
        schedule's densities, or the robust law's (the densest latest estimate) once that is GUARD_TOL above it."""
        base = super().rho_guard()
        rho = self._plan_rho
        if rho is None and self._tracking and self.schedule is not None:
            rho = self.schedule.rho_kg_m3
        if rho is None:
            return base
        return max(self.limits.rho_guard_kg_m3, *rho, base / (1.0 + GUARD_TOL))

    def solve_schedule(self, rho_day: float, rho_night: float, day_arc_rad: float, night_arc_rad: float,
                       start: PeriodicOrbit | None = None) -> PeriodicOrbit | None:
        """(P1) of the robust law with the guard (A4) at these densities; when a solve again finds none, the schedule
        ``start`` it started from is kept if it has the same steps."""
        self._plan_rho = (rho_day, rho_night)
        try:
            sched = super().solve_schedule(rho_day, rho_night, day_arc_rad, night_arc_rad, start=start)
        finally:
            self._plan_rho = None
        n = steps_in(day_arc_rad, self.step_rad) + steps_in(night_arc_rad, self.step_rad)
        if sched is None and start is not None and start.u_m_s.size == n:
            return start
        return sched

    def _arc_completed(self, day: bool) -> None:
        """Keep the mean density of the arc just completed for (A3), after the run of arcs of its type that agree."""
        rho = self.rho_arc[day]
        means = self._arc_means[day]
        if means and abs(rho / (math.fsum(means) / len(means)) - 1.0) > ARC_AGREE:
            means.clear()  # the density moved: start the average again
        means.append(rho)

    def schedule_densities(self, day_now: bool) -> tuple[float, float]:
        """(day, night) densities for (P1), (A3): per arc type the average of the completed arcs' means that agree
        within ARC_AGREE; the robust law's (the last arc's mean or the arc in progress's opening estimate) for a type
        without such a run, or when the arc in progress opened more than ARC_AGREE off the average."""
        rho = list(super().schedule_densities(day_now))
        for i, day in enumerate((True, False)):
            means = self._arc_means[day]
            if means:
                avg = math.fsum(means) / len(means)
                if abs(rho[i] / avg - 1.0) <= ARC_AGREE:
                    rho[i] = avg
        return rho[0], rho[1]

    def schedule_tol(self) -> float:
        """FINE_TOL for the first FINE_SOLVES solves of (P1), the robust law's SCHEDULE_TOL after them."""
        return FINE_TOL if self.schedule_solves < FINE_SOLVES else super().schedule_tol()

    def schedule_reel(self) -> ReelActuator | None:
        """The plant's reel (R1) from the run's ``reel_*`` parameters (None when it follows the command exactly):
        (P1) plans its commands through the reel's lag and acceleration limit, so the tracked schedule is one the
        reel can follow."""
        reel = ReelActuator.from_params(self.params)
        return None if reel.passthrough else reel

    def raw_rate(self, state: StateLike, theta_prime: float, day: bool) -> float:
        """The robust law's rate on the band re-centred on the arc densities measured so far, m/s."""
        obs = [r for r in self.rho_arc.values() if math.isfinite(r) and r > 0.0]
        s = band_scale(obs, *self._band)
        if abs(s / self.scale - 1.0) > SCALE_TOL:
            self.rescale(s)
        if self._prev_day is not None and day != self._prev_day and self._prev_day in self.rho_spread:
            self._arc_completed(self._prev_day)
        self._tracking = self.periodic_schedule(state.psi_rad) is not None
        state, theta_prime = self._tracked_state(state, theta_prime, day)
        plan = self._entry(state, theta_prime)
        k = None if plan is None else plan.step(state.psi_rad)
        if plan is not None and k is not None:
            gain = None if self._plan_gains is None else self._plan_gains[k]
            return self._follow(state, theta_prime, plan.x[k], float(plan.u_m_s[k]), gain)
        return super().raw_rate(state, theta_prime, day)

    def track(self, state: StateLike, theta_prime: float, x_ref: np.ndarray, feedforward_m_s: float) -> float:
        """The rate that tracks the schedule's ``x_ref`` at this step: with the periodic LQR of (T2) once an entry
        plan (E2) has brought the state near the schedule, else the robust law's tracking, m/s."""
        sched = self.schedule
        arcs = self._arcs(state.psi_rad)
        gain = None
        if (sched is not None and self.entry is not None and self._gains is not None and sched is self._entry_for
                and arcs is not None):
            gain = self._gains[0][sched.index(arcs[0], arcs[1])]
        return self._follow(state, theta_prime, x_ref, feedforward_m_s, gain)

    def _follow(self, state: StateLike, theta_prime: float, x_ref: np.ndarray, feedforward_m_s: float,
                gain: np.ndarray | None) -> float:
        """``feedforward_m_s`` - K dx with the LQR gain ``gain`` of (T2), or the robust law's tracking without one."""
        if gain is None:
            return super().track(state, theta_prime, x_ref, feedforward_m_s)
        dx = (state.theta_rad - x_ref[0], theta_prime - x_ref[1], math.log(state.length_m) - x_ref[2])
        return feedforward_m_s - float(gain[0] * dx[0] + gain[1] * dx[1] + gain[2] * dx[2])

    def _entry(self, state: StateLike, theta_prime: float) -> EntryPlan | None:
        """The entry plan (E2) onto the schedule tracked, planned at the first step of each new schedule, and the
        LQR gains of (T2) along it and along the schedule."""
        sched = self.schedule if self._tracking else None
        if sched is None:
            return None
        if sched is self._entry_for:
            return self.entry
        self._entry_for = sched
        self.entry = None
        self._plan_gains = None
        arcs = self._arcs(state.psi_rad)
        if arcs is None:
            return None
        lim = self.limits
        j0 = sched.index(arcs[0], arcs[1])
        self.entry = entry_plan(sched, (state.theta_rad, theta_prime, math.log(state.length_m)), j0, state.psi_rad,
                                self.k_rho, self.omega, lim.max_rate_m_s,
                                self.schedule_min_length_m(), lim.max_length_m,
                                reel=self._reel, command_m_s=self.last_command_m_s)
        if self.entry is not None:
            self._gains = periodic_lqr(sched, self.k_rho, self.omega, lim.max_rate_m_s)
            self._plan_gains = plan_lqr(self.entry, self._gains[1][j0], self.omega, lim.max_rate_m_s)
        return self.entry

    def _tracked_state(self, state: StateLike, theta_prime: float, day: bool) -> tuple[StateLike, float]:
        """The state the tracking feedback uses: the filter's, or the prediction (A2) while its density is unusable."""
        psi = state.psi_rad
        x = (state.theta_rad, theta_prime, math.log(state.length_m))
        used, self._used = self._used, None
        # the reel's mean rate over the last step, from the commands the law gave it (R1)
        rate = self.last_command_m_s
        if used is not None and self._reel is not None:
            rate = self._reel.apply(rate, (psi - used[0]) / self.omega)
        fd = self.filter_density
        sched = self.schedule
        if (self._tracking and sched is not None and used is not None and fd is not None and math.isnan(fd)
                and self._predicted < PREDICT_MAX_STEPS):
            x = step_state(used[1], rate, used[2], psi - used[0], self.omega)
            self._predicted += 1
            self.predicted_steps += 1
            state = LawInput(psi, 0.0, x[0], x[1] * self.omega, math.exp(x[2]), rate)
        else:
            self._predicted = 0
        rho = sched.rho_kg_m3[0 if day else 1] if sched is not None else math.nan
        self._used = (psi, x, self.k_rho * rho)
        return state, x[1]
