"""Advance one run one step at a time, with the density of each step given from outside (the ROS simulator's path).

The steps are those of the run's :class:`~tether_sim.core.schedule.Schedule` and the arithmetic that of
:meth:`Simulation.run <tether_sim.core.simulation.Simulation.run>`, so a ROS run and a library run give the same
numbers (test_dynamics.py, test_integrator.py).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from tether_sim.core import beads
from tether_sim.core.integrators import extended as dynamics
from tether_sim.core.integrators import extended_taylor, taylor_adaptive, taylor_run
from tether_sim.core.integrators import taylor as kernels
from tether_sim.core.reel import ReelActuator
from tether_sim.core.results import Crossing, Event, IntegrationError, SlackEvent, State
from tether_sim.errors import ParameterError

if TYPE_CHECKING:
    from tether_sim.core.simulation import Simulation

__all__ = ["Stepper"]


class Stepper:
    """Advance one run one step at a time, with the density of each step supplied from outside.

    The schedule and the arithmetic are those of :meth:`Simulation.run`:
    ``peek()`` says where the next step starts and ends, ``advance(rho)``
    integrates it with density ``rho`` (kg/m^3) and returns the events
    (crossings of the horizontal, a slack tether) it contained;
    ``advance(rho, length_rate_cmd_m_s)`` holds a commanded reel rate over
    the step instead of the scenario's length law (clipped at the length
    limits).  A paper-model step (in-plane, constant length) is the Taylor
    arithmetic of :meth:`Simulation.run` (two-level density: the adaptive step
    covering the step's end, carried from one call to the next, and its
    crossings reported with the step that holds them); a beads tether one
    solve of :func:`tether_sim.core.beads.advance` per step with the step's density held and the
    integrator's carry handed on, as :meth:`Simulation.run` steps it (the same bits; theta, phi and l those
    of the chord, ``bead_positions_m`` and ``segment_tensions_n`` the shape; a reel command pays out or
    takes up the deployer-side segment); an extended-model step of a run on the Taylor steps
    (:attr:`Simulation.extended_taylor`, no reel command) the sample of the kernel's ``sample_at``
    (:attr:`Simulation.taylor_kernel`: :func:`extended_taylor.sample_at
    <tether_sim.core.integrators.extended_taylor.sample_at>` or :func:`rigid_tether_taylor.sample_at
    <tether_sim.core.integrators.rigid_tether_taylor.sample_at>`; a state set out of the plane of the latter
    and the rest of the run: RK8 steps)
    (the adaptive steps of the library run, carried from one call to the next;
    from a step where T <= 0 at a sample or a step end on, RK8 steps, which
    locate the slack event, as in :meth:`Simulation.run`); any other an RK8 step
    of :mod:`tether_sim.core.integrators.extended`.  After the last step (or a slack rigid
    tether; a beads tether's slack segments carry no tension and the run goes on)
    ``done`` is true and ``advance`` raises, as scipy's solvers do.
    """

    CAPACITY = 4096  # events one step can report (a fast rotor crosses at most once per substep)

    def __init__(self, sim: Simulation):
        self.sim = sim
        self._u = np.empty(kernels.ORDER_MAX + 2)
        self._s = np.empty(kernels.ORDER_MAX + 2)
        self._c = np.empty(kernels.ORDER_MAX + 2)
        self._cx = [np.empty(2) for _ in range(3)]
        self._x = [np.empty(self.CAPACITY) for _ in range(3)]
        self._ex = [np.empty(64), np.empty(64, dtype=np.int64), np.empty(64), np.empty(64)]
        self._work = np.empty((12, dynamics.NSTATE))
        self._ws = np.empty((5, dynamics.NSTATE))
        self.reel = ReelActuator.from_params(sim.params)  # (R1): what the winch makes of a commanded rate
        # the adaptive steps of a two-level density (those of Simulation.run): the step covering the next
        # sample, and its crossings not yet reported (a step may span several samples)
        self._adaptive = not sim.extended and sim.model.width_rad == 0.0
        self._st = np.zeros(8)
        self._cbuf = np.empty((3, taylor_adaptive.CROSS_ROOM))
        # the extended model's adaptive Taylor steps (Simulation.extended_taylor): the step covering the next
        # sample and its series, carried from one call to the next, as extended_taylor.run_steps takes them
        self._ext_taylor = sim.extended_taylor
        kern = self._kern = (sim.taylor_kernel if self._ext_taylor else None) or extended_taylor
        self._et_st = np.zeros(kern.NST)
        self._et_x = np.zeros((kern.NROWS, kern.ORDER + 2))
        self._et_y = np.empty(dynamics.NSTATE)
        self._et_ye = np.empty(dynamics.NSTATE)
        self._et_row = np.empty(0)
        self.beads = beads.BeadModel.from_sim(sim) if sim.tether.model == "beads" else None
        """The bead tether of a ``tether_model: beads`` run (None: rigid)."""
        self.segment_lengths_m = np.empty(0)
        """Length of every segment of a beads tether, main body's first, m (empty: rigid)."""
        self.segment_tensions_n = np.empty(0)
        """Elastic tension of every segment of a beads tether (0: slack), N (empty: rigid)."""
        self._bead_kappas = beads.step_kappas(sim) if self.beads is not None else np.empty(0)
        self.reset()

    def reset(self) -> None:
        """Back to the initial state."""
        s = self.sim
        self.psi = s.psi_start
        self.theta = s.theta_start
        self.theta_prime = s.theta_prime_start
        self.phi = s.phi_start
        self.phi_prime = s.phi_prime_start
        self.length_m = s.length_start_m
        la, lb = s.law_coefficients(s.psi_start)
        self.length_prime = la + lb * self.length_m
        self.reel.reset(self.length_prime * s.config.omega_rad_s)
        self.steps = 0
        self.slack: SlackEvent | None = None
        self.max_abs_theta = abs(self.theta)
        self._ad_valid = False
        self._et_valid = False
        self._et_last: tuple[float, ...] = ()
        self._et_rk8 = False  # the RK8 steps from a step whose Taylor sample or step end had T <= 0 on
        self._pending: list[tuple[float, float, float]] = []
        a, b = self.peek() if not self.done else (self.psi, self.psi)
        if self.beads is not None:
            self._bead_y = beads.start_state(self.beads, s)
            self._rest_total_m = s.length_start_m
            self._bead_carry = beads.Carry.new(self.beads.n)
            self._set_chord()
            return
        self.tension_n = self._tension(self.sim.model.step_density(a, b), la, lb)

    def _set_chord(self) -> None:
        """theta, phi, l (and rates) of the chord and the subsatellite segment's tension from the bead state."""
        assert self.beads is not None
        th, self.theta_prime, self.phi, self.phi_prime, self.length_m, self.length_prime = beads.chord(
            self._bead_y, self.beads.n)
        self.theta = th if self.steps == 0 else beads.unwrap(self.theta, th)
        self.max_abs_theta = max(self.max_abs_theta, abs(self.theta))
        self.segment_lengths_m, self.segment_tensions_n = beads.segment_tensions(self.beads, self._bead_y,
                                                                                 self._rest_total_m)
        self.tension_n = float(self.segment_tensions_n[-1])

    @property
    def bead_positions_m(self) -> np.ndarray:
        """(N + 1, 3) main body, inner beads and subsatellite in (radial, along-track, normal), m (beads runs)."""
        if self.beads is None:
            raise ParameterError("tether_model", "bead positions exist for tether_model beads only")
        return beads.shape(self._bead_y, self.beads.n)[0]

    def _beads_advance(self, rho: float, psi_a: float, psi_b: float, cmd: float | None) -> list[Event]:
        """One step of the bead tether (:func:`tether_sim.core.beads.advance`, the carry of the step before: the
        arithmetic of :func:`beads.integrate <tether_sim.core.beads.integrate>`), its chord's crossings.

        A commanded reel rate (R1) changes the deployer-side segment's rest length at that rate, held over the
        step; the reel stops where the tether's rest length reaches a length limit or leaves that segment
        shorter than :data:`tether_sim.core.beads.MIN_FIRST_SEGMENT` of its rest length at the start.
        """
        assert self.beads is not None
        sim = self.sim
        kappa = float(self._bead_kappas[self.steps])
        if cmd is None:
            pieces = [(psi_b - psi_a, *sim.law_coefficients(psi_a))]
        else:
            rate = self.reel.apply(float(cmd), (psi_b - psi_a) / sim.config.omega_rad_s)
            floor = max(sim.length_min_m, beads.shortest_rest_m(self.beads))
            pieces = [(hh, la, 0.0) for hh, la in self._segments(psi_b - psi_a, rate, self._rest_total_m, floor)]
            if len(pieces) > 1 or (rate != 0.0 and pieces[0][1] == 0.0):
                self.reel.stop()
        found: list[Event] = []
        y, x0 = self._bead_y, psi_a
        for i, (hh, la, lb) in enumerate(pieces):
            x1 = psi_b if i == len(pieces) - 1 else x0 + hh
            y, self._rest_total_m, events, _calls = beads.advance(self.beads, y, x0, x1, rho, kappa, la, lb,
                                                                  self._rest_total_m, self._bead_carry)
            found += [sim._crossing(te, *beads.crossing_target(self.theta, ye, self.beads.n)) for te, ye in events]
            x0 = x1
        if not np.all(np.isfinite(y)):
            raise IntegrationError(f"the bead integration diverged at step {self.steps + 1}: lower step_deg")
        self._bead_y = y
        self.psi = psi_b
        self.steps += 1
        self._set_chord()
        return found

    def _tension(self, rho: float, la: float, lb: float) -> float:
        q = self.sim.step_q(self.psi, self.psi, rho, la, lb)
        y = np.array([self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m])
        t = float(dynamics.tension_scaled(0.0, y, q)) * self.sim.config.tension_scale_n_per_m
        # at the slack event: the located zero of T, never a rounding above it (a slack sample reads slack)
        return min(t, 0.0) if self.slack is not None else t

    @property
    def done(self) -> bool:
        """Whether the run is over (the end reached or the tether slack)."""
        return bool(self.slack is not None or self.psi >= self.sim.psi_end - kernels.SNAP)

    @property
    def time_s(self) -> float:
        """Simulated time of the current state, s."""
        return (self.psi - self.sim.psi_start) / self.sim.config.omega_rad_s

    @property
    def state(self) -> State:
        """The current state."""
        om = self.sim.config.omega_rad_s
        return State(self.psi, self.time_s, self.theta, self.theta_prime * om, self.phi, self.phi_prime * om,
                     self.length_m, self.length_prime * om, self.tension_n)

    def _row(self) -> list[float]:
        om = self.sim.config.omega_rad_s
        return [self.psi, self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m,
                self.length_prime * om, self.tension_n]

    def peek(self) -> tuple[float, float]:
        """(psi at the start, psi at the end) of the next step, rad (the run's :class:`Schedule`)."""
        sched = self.sim.schedule
        return sched.interval(min(self.steps, sched.n_steps - 1)) if sched.n_steps else (self.psi, self.psi)

    def _segments(self, h: float, cmd: float, length_m: float | None = None,
                  floor_m: float | None = None) -> list[tuple[float, float]]:
        """(length of Psi, la) pieces of a commanded step: the command, then 0 once a length limit is reached
        (the tether's ``length_m``, by default the current length; ``floor_m``, by default ``length_min_m``)."""
        la = cmd / self.sim.config.omega_rad_s
        lim = min(self.sim.length_max_m, self.sim.length_room_m) if la > 0 else (
            self.sim.length_min_m if floor_m is None else floor_m)
        if la == 0.0:
            return [(h, 0.0)]
        room = (lim - (self.length_m if length_m is None else length_m)) / la  # Psi until the limit (<= 0: there)
        if room <= 1e-12 * h:
            return [(h, 0.0)]
        if room >= h:
            return [(h, la)]
        return [(room, la), (h - room, 0.0)]

    def _adaptive_advance(self, c: float, psi_a: float, psi_b: float, found: list[Event]) -> None:
        """The samples of :func:`taylor_adaptive.run_adaptive`, one at a time: its very steps and polynomials.

        A step begins the arc at its first sample (or again when C differs from the step's, e.g. after a
        reel command changed the length); crossings are reported with the sample interval holding them.
        """
        st, x = self._st, self._x
        sched = self.sim.schedule
        arc = sched.arc_of_step(self.steps)
        b = sched.arc(arc)[1]
        if not self._ad_valid or self.steps == sched.first_step(arc) or st[taylor_adaptive.AD_C] != c:
            st[taylor_adaptive.AD_MAX] = self.max_abs_theta
            nx = taylor_adaptive.adaptive_begin(st, self._u, self._s, self._c, self._cbuf, psi_a, self.theta,
                                        self.theta_prime, c, b, *x, 0)
            self._pending += [(x[0][i], x[1][i], x[2][i]) for i in range(min(nx, self.CAPACITY))]
            self._ad_valid = True
        th, w, nx = taylor_adaptive.adaptive_to(st, self._u, self._s, self._c, self._cbuf, psi_b, b, *x, 0)
        self._pending += [(x[0][i], x[1][i], x[2][i]) for i in range(min(nx, self.CAPACITY))]
        if self._pending:
            end = psi_b >= b
            due = [p for p in self._pending if end or p[0] <= psi_b]
            self._pending = [p for p in self._pending if not (end or p[0] <= psi_b)]
            found += [self.sim._crossing(*p) for p in due]
        self.theta, self.theta_prime = float(th), float(w)
        self.max_abs_theta = float(st[taylor_adaptive.AD_MAX])

    def _ext_taylor_advance(self, rho: float, psi_a: float, psi_b: float, la: float, lb: float) -> list[Event] | None:
        """The sample at ``psi_b`` of the Taylor kernel's ``run_steps``: its very steps and polynomials (an arc
        begins at its first step, or again when the step's parameters differ from the arc's, e.g. a density
        from outside).  None when T <= 0 at the sample or a step end passed: the step and the rest of the
        run are RK8 steps (which locate the slack event), as :meth:`Simulation.run` takes them."""
        sim = self.sim
        sched = sim.schedule
        q = sim.step_q(psi_a, psi_b, rho, la, lb)
        row = np.delete(q, 6)
        arc = sched.arc_of_step(self.steps)
        first = sched.first_step(arc)
        _, b, n_arc, _ = sched.arc(arc)
        st, x, cbuf, xs = self._et_st, self._et_x, self._cbuf, self._x
        pending = list(self._pending)
        now = (self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m)
        moved = now != self._et_last  # a state set from outside: a new arc from it
        if moved or not self._et_valid or self.steps == first or not np.array_equal(row, self._et_row):
            y = self._et_y
            y[:] = now
            # slack where the step starts (the RK8 step's event there), or out of the plane of an in-plane kernel
            if ((moved or self.steps == 0) and not dynamics.tension_scaled(0.0, y, q) > 0.0) or not (
                    self._kern is extended_taylor or self.phi == self.phi_prime == 0.0):
                self._et_rk8 = True
                self._et_valid = False
                self._pending = []
                return None
            pending = [] if moved else pending
            nx = self._kern.arc_begin(st, x, y, cbuf, psi_a, b, q, *xs, 0)
            pending += [(xs[0][i], xs[1][i], xs[2][i]) for i in range(min(nx, self.CAPACITY))]
            self._et_row = row
            self._et_valid = True
        arc_last = self.steps == first + n_arc - 1
        ye = self._et_ye
        t, nx, taut = self._kern.sample_at(st, x, self._et_y, ye, cbuf, psi_b, arc_last, *xs, 0)
        if not taut:
            self._et_rk8 = True
            self._et_valid = False
            self._pending = []
            return None
        pending += [(xs[0][i], xs[1][i], xs[2][i]) for i in range(min(nx, self.CAPACITY))]
        found: list[Event] = [sim._crossing(*p) for p in pending if arc_last or p[0] <= psi_b]
        self._pending = [p for p in pending if not (arc_last or p[0] <= psi_b)]
        self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m = (float(v) for v in ye)
        self._et_last = (self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m)
        if not all(math.isfinite(v) for v in ye):
            raise IntegrationError(f"the integration diverged at step {self.steps + 1}: lower step_deg")
        self.max_abs_theta = max(self.max_abs_theta, abs(self.theta))
        self.length_prime = la + lb * self.length_m
        self.psi = psi_b
        self.steps += 1
        self.tension_n = t * sim.config.tension_scale_n_per_m
        return found

    def _paper_slack(self, start: tuple[float, float, float], c: float, psi_a: float, psi_b: float,
                     found: list[Event]) -> float:
        """The slack event of a paper-model step (:func:`taylor_run.slack_in_step`, the search of
        :meth:`Simulation.run`): the state set to it, its crossings after it dropped; the step's end Psi."""
        x, th, w, mx = taylor_run.slack_in_step(start[0], start[1], c, psi_b - psi_a, self.theta, self.theta_prime)
        if x < 0.0:
            return psi_b
        psi_s = psi_a + float(x)
        self.theta, self.theta_prime, self.max_abs_theta = float(th), float(w), max(start[2], float(mx))
        self.slack = self.sim._slack(psi_s, self.theta_prime, self.theta, self.length_m)
        found[:] = [e for e in found if e.psi_rad <= psi_s] + [self.slack]
        self._pending = []
        return psi_s

    def _taylor_slack(self, y: np.ndarray, q: np.ndarray, psi_a: float, psi_b: float, max_abs: float,
                      found: list[Event]) -> float:
        """The slack event of the step the RK8 steps took over when their samples of T missed the dip the Taylor
        steps hold (the kernel's ``slack_in_step``, as :meth:`Simulation.run` locates it): the state set
        to it, the crossings after it dropped; the step's end Psi."""
        ys = np.empty(dynamics.NSTATE)
        z = float(self._kern.slack_in_step(y, psi_b - psi_a, q, ys))
        if z < 0.0:
            return psi_b
        psi_s = psi_a + z
        self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m = (float(v) for v in ys)
        self.max_abs_theta = max(max_abs, abs(self.theta))
        self.slack = self.sim._slack(psi_s, self.theta_prime, self.theta, self.length_m)
        found[:] = [e for e in found if isinstance(e, Crossing) and e.psi_rad <= psi_s] + [self.slack]
        return psi_s

    def _rk8_advance(self, rho: float, psi_a: float, psi_b: float, segments: list[tuple[float, float, float]],
                     found: list[Event]) -> tuple[float, float, float]:
        """The RK8 steps of :func:`extended.advance` over the (length of Psi, la, lb) pieces of a step, its events
        into ``found``; (the step's end Psi (the slack point if it went slack), la, lb of the last piece)."""
        sim = self.sim
        self._ad_valid = False
        y = np.array([self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m])
        x0 = psi_a
        la = lb = 0.0
        for hh, la, lb in segments:
            q = sim.step_q(x0, x0 + hh, rho, la, lb)
            try:
                m, stop = dynamics.advance(y, x0, hh, q, *self._ex, self._work, self._ws)
            except ValueError as exc:  # dynamics.SPIN_UP_MESSAGE: the substep bound
                raise IntegrationError(str(exc)) from None
            for i in range(m):
                if self._ex[1][i] == dynamics.KIND_CROSSING:
                    found.append(sim._crossing(x0 + self._ex[0][i], self._ex[2][i], self._ex[3][i]))
            if stop >= 0.0:
                psi_b = x0 + stop
                self.slack = sim._slack(psi_b, float(y[1]), float(y[0]), float(y[4]))
                found.append(self.slack)
                break
            x0 += hh
        self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m = (float(v) for v in y)
        self.max_abs_theta = max(self.max_abs_theta, abs(self.theta))
        if not all(math.isfinite(v) for v in y):
            raise IntegrationError(f"the integration diverged at step {self.steps + 1}: lower step_deg")
        return psi_b, la, lb

    def _check_advance(self, rho: float, length_rate_cmd_m_s: float | None) -> None:
        """Refuse a step after the end, a density that is not one, a reel command that is not finite."""
        if self.done:
            raise RuntimeError("Stepper.advance after the run is done (end reached or tether slack): reset() first")
        if rho < 0 or not math.isfinite(rho):
            raise ParameterError("density", f"must be a finite density >= 0 kg/m^3, got {rho!r}")
        if length_rate_cmd_m_s is not None and not math.isfinite(length_rate_cmd_m_s):
            raise ParameterError("length_rate_cmd_m_s", f"must be a finite reel rate, got {length_rate_cmd_m_s!r}")

    def advance(self, rho: float, length_rate_cmd_m_s: float | None = None) -> list[Event]:
        """Integrate the next step with density ``rho`` (kg/m^3); returns its events (crossings, slack).

        ``length_rate_cmd_m_s``: a commanded reel rate dl/dt (m/s), held over the step (None: the scenario's
        length law).
        """
        self._check_advance(rho, length_rate_cmd_m_s)
        sim = self.sim
        psi_a, psi_b = self.peek()
        if self.beads is not None:
            return self._beads_advance(rho, psi_a, psi_b, length_rate_cmd_m_s)
        # the Taylor kernel steps by its arc's equal step, the extended model from psi_a to psi_b (as their runs do)
        h = psi_b - psi_a if sim.extended else sim.schedule.arc_step(self.steps)
        if length_rate_cmd_m_s is None:
            segments = [(h, *sim.law_coefficients(psi_a))]
        else:
            rate = self.reel.apply(float(length_rate_cmd_m_s), h / sim.config.omega_rad_s)
            segments = [(hh, la, 0.0) for hh, la in self._segments(h, rate)]
            if len(segments) > 1 or (rate != 0.0 and segments[0][1] == 0.0):
                self.reel.stop()  # a length limit stopped the reel within the step
        taylor = (not sim.extended and len(segments) == 1 and segments[0][1] == 0.0 and segments[0][2] == 0.0
                  and self.phi == 0.0 and self.phi_prime == 0.0)
        handover = False
        if self._ext_taylor and not self._et_rk8 and length_rate_cmd_m_s is None:
            done = self._ext_taylor_advance(rho, psi_a, psi_b, *segments[0][1:])
            if done is not None:
                return done
            handover = True  # the step whose Taylor steps hold T <= 0
        elif self._ext_taylor:
            self._et_valid = False  # a commanded step: RK8, and the next Taylor step begins from its end
            self._pending = []
        found: list[Event] = []
        start = (self.theta, self.theta_prime, self.max_abs_theta)
        y_a = np.array([self.theta, self.theta_prime, self.phi, self.phi_prime, self.length_m])
        if taylor and self._adaptive:
            c = sim.config.drag_parameter_at_length(rho, self.length_m)
            self._adaptive_advance(c, psi_a, psi_b, found)
            la = lb = 0.0
        elif taylor:
            c = sim.config.drag_parameter_at_length(rho, self.length_m)
            th1, w1, nx, self.max_abs_theta = kernels.taylor_step(self.theta, self.theta_prime, c, h,
                                                                  kernels.order_for(h), psi_a, self._u,
                                                                  self._s, self._c, *self._cx, *self._x, 0,
                                                                  self.max_abs_theta)
            found += [sim._crossing(self._x[0][i], self._x[1][i], self._x[2][i])
                      for i in range(min(nx, self.CAPACITY))]
            self.theta, self.theta_prime = float(th1), float(w1)
            la = lb = 0.0
        if taylor:
            psi_b = self._paper_slack(start, c, psi_a, psi_b, found)
        else:
            h_b = psi_b
            psi_b, la, lb = self._rk8_advance(rho, psi_a, psi_b, segments, found)
            if handover and self.slack is None:
                psi_b = self._taylor_slack(y_a, sim.step_q(psi_a, h_b, rho, la, lb), psi_a, h_b, start[2], found)
        self.length_prime = la + lb * self.length_m
        self.psi = psi_b
        self.steps += 1
        self.tension_n = self._tension(rho, la, lb)
        return found
