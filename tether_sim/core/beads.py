"""Flexible tether: lumped masses joined by tension-only elastic segments (``tether_model: beads``).

The reference model of tether dynamics (GTOSS, TetherSim, Tethers.jl): the
tether of rest length L is cut into N segments; bead 0 is the main body (on
its circular orbit, much heavier: it does not move), beads 1..N-1 carry the
tether's mass lambda L / N each, bead N is the subsatellite (m plus half a
segment).  Positions r_j are in the main body's rotating orbital frame (x
radial outward, y along the orbital velocity, z the orbit normal; m),
time is Psi = omega t and ``' = d/dPsi``.  Every bead obeys

    (B1) r_j'' = -2 z x r_j' + [(R + x_j), y_j, 0] - R^3 (R x_hat + r_j) / |R x_hat + r_j|^3
                 + (F_el + F_drag)_j / (m_j omega^2)

(central gravity relative to the orbiting main body, exact: large bows are
right; its linearisation is the Hill field 3x, 0, -z of the rigid model).
Segment j (beads j-1 and j, rest length L_j, extension e_j = |r_j - r_{j-1}| - L_j)
pulls both ends with

    (B2) T_j = max(0, EA e_j / L_j + c_j omega e_j' r_j)  if e_j > 0, else 0   (tension only: slack carries none)

c_j = 2 zeta sqrt(EA / L_j * mu_j), mu_j the reduced mass of its beads (zeta:
``tether_damping_ratio``, the damping ratio of the segment's axial mode); r_j = min(1, e_j / (eps L_j)),
eps = :data:`~tether_sim.core.beads_kernels.DASHPOT_RAMP_STRAIN`, engages the dashpot without a jump.
Drag: the subsatellite as in the rigid model at its own altitude; segment
j carries 1/2 rho(h_j) C_Dt d (R omega)^2 |w_n| w_n |r_j - r_{j-1}|, half to
each end bead, w_n the wind normal to the segment and h_j the altitude of
its midpoint (``drag_altitude``, as the rigid model).  The reel pays out at
the main body (the length law, or a commanded rate in the Stepper): the deployer-side segment's
rest length is L(Psi) - (N - 1) L_0 / N while the others keep L_0 / N (the reeled material's
mass belongs to the main body; the bead masses stay those of the start, and the reel stops at
:data:`MIN_FIRST_SEGMENT` of L_0 / N: the beads are not re-cut).

Without drag, damping and reel, the Jacobi integral

    (B3) J = sum_j m_j [1/2 |r_j'|^2 - R x_j - 1/2 (x_j^2 + y_j^2) - (R^3/|R x_hat + r_j| - R^2)] omega^2
             + sum_j EA e_j^2 / (2 L_j)   (taut segments)

is conserved; with damping dJ/dt is minus the dashpot power, whose integral
the run carries as an extra state (``damping_work_j``).

Stiffness: the axial modes of a 20-segment Dyneema tether are ~1e5 times faster than the libration, so the run
uses Radau IIA (implicit, L-stable, order 5), compiled for this system in
:mod:`tether_sim.core.integrators.beads_radau`: Newton on the analytic, block-tridiagonal Jacobian (each bead
couples to its neighbours only) costs O(N) per iteration, and the steps follow the libration and the bow, not
the axial period. A run is one call per schedule step with the step's density held and the integrator's state
carried (:func:`advance`), lockstep or not. The run starts bowed (:meth:`BeadModel.bowed_state`: the beads in
quasi-static equilibrium under the initial drag about the rigid model's chord), so the transverse string modes
start at rest instead of ringing through the run. scipy's Radau on the same equations (``method="scipy"``) is
the independent reference. theta, phi and l reported are those of the chord from the main body to the
subsatellite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.sparse import csc_matrix

from tether_sim.core.beads_kernels import chord, segment_lengths, shape
from tether_sim.core.beads_kernels import jacobian as _jac
from tether_sim.core.beads_kernels import rhs as _rhs

__all__ = ["BeadModel", "BeadRun", "Carry", "chord", "jacobi", "integrate", "start_state", "advance", "shape",
           "segment_lengths", "segment_tensions", "unwrap", "crossing_target", "step_kappas", "shortest_rest_m",
           "RTOL", "ATOL_M", "MIN_FIRST_SEGMENT", "METHODS"]

RTOL = 1e-8
"""Relative tolerance of the Radau integration."""
ATOL_M = 1e-4
"""Absolute tolerance of positions (m) and velocities (m/rad)."""
MIN_FIRST_SEGMENT = 0.1
"""The reel takes up the deployer-side segment down to this fraction of the other segments' rest length."""


def shortest_rest_m(model: BeadModel) -> float:
    """The shortest rest length of the whole tether the reel may take it to (m): segment 1 at
    :data:`MIN_FIRST_SEGMENT` of the others' rest length (the beads are not re-cut as the tether is reeled)."""
    return (model.n - 1 + MIN_FIRST_SEGMENT) * model.rest0_m


@dataclass
class BeadModel:
    """The bead tether of one run (SI, built by :meth:`from_sim`)."""

    n: int
    radius_m: float
    omega_rad_s: float
    masses_kg: np.ndarray
    mass_sub_kg: float
    ea_n: float
    zeta: float
    rest0_m: float
    """Rest length of every segment but the deployer-side one, m."""
    drag_scale_m_per_rho: float
    """C_D A R^2 / (2 m): times rho the rigid model's d0."""
    tether_drag_per_rho: float
    """C_Dt d R^2 / 2: times rho the segment drag scale (force per length over omega^2 per |w_n| w_n)."""
    wind: tuple[float, float, float]
    hill: bool = False
    """Linearised (Hill) gravity instead of the central field (verification against the rigid model)."""

    @classmethod
    def from_sim(cls, sim: Any, hill: bool = False) -> BeadModel:
        """The bead tether of the run ``sim`` (its parameters, start length); ``hill``: linearised (Hill) gravity."""
        p = sim.params
        n = int(p["tether_segments"])
        lam = p["tether_linear_density_kg_m"]
        length = sim.length_start_m
        m = p["mass_kg"]
        seg = lam * length / n
        masses = np.full(n, seg)
        masses[-1] = m + 0.5 * seg
        cfg = sim.config
        return cls(n, cfg.orbit_radius_m, cfg.omega_rad_s, masses, m, p["tether_axial_stiffness_n"],
                   p["tether_damping_ratio"], length / n, cfg.drag_scale_m(1.0),
                   p["tether_drag_coefficient"] * p["tether_diameter_m"] * cfg.orbit_radius_m ** 2 / 2.0,
                   sim.wind, hill)

    def reduced_masses(self) -> np.ndarray:
        """mu_j of (B2): the reduced mass of segment j's end beads (the main body's end fixed), kg."""
        m = self.masses_kg
        mu = np.empty(self.n)
        mu[0] = m[0]
        mu[1:] = m[:-1] * m[1:] / (m[:-1] + m[1:])
        return mu

    def damping(self, rest: np.ndarray) -> np.ndarray:
        """c_j of (B2), N s/m."""
        return np.asarray(2.0 * self.zeta * np.sqrt(self.ea_n / rest * self.reduced_masses()))

    def step_parameters(self, a: float, la: float, lb: float, total_a: float, rho_kg_m3: float,
                        kappa: float) -> np.ndarray:
        """The parameter vector of :func:`tether_sim.core.integrators.beads_radau.advance_step` for a step from
        ``a`` with the length law la, lb from the rest length ``total_a`` (m), density and 1/H held."""
        wy, wz_amp, u_off = self.wind
        return np.array([self.radius_m, self.mass_sub_kg / self.masses_kg[-1], self.rest0_m, self.ea_n, self.zeta,
                         self.omega_rad_s, self.drag_scale_m_per_rho, self.tether_drag_per_rho, wy, wz_amp, u_off,
                         a, la, lb, total_a, rho_kg_m3, kappa])

    def rest_lengths(self, total_m: float) -> np.ndarray:
        """Rest length of every segment for a whole tether of ``total_m`` (the reel takes up the first), m."""
        rest = np.full(self.n, self.rest0_m)
        rest[0] = total_m - (self.n - 1) * self.rest0_m
        return rest

    def initial_state(self, theta: float, theta_p: float, phi: float, phi_p: float, length_m: float,
                      length_p: float, tension_sub_n: float) -> np.ndarray:
        """Beads on the straight rigid tether, moving with it, each segment stretched by its quasi-static tension.

        Along a straight tether turning with the rigid model's rates the specific force is s Lambda omega^2,
        Lambda = phi'^2 + cos^2 phi (1 + theta')^2 + 3 cos^2 phi cos^2 theta - 1 (the bracket of E3), so
        segment j carries T_j = T_sub + omega^2 Lambda (sum_{k >= j} m_k s_k - m l), T_sub the rigid model's
        tension at the subsatellite: the axial modes start at rest.
        """
        rest = self.rest_lengths(length_m)
        s_rest = np.cumsum(rest)
        ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
        lam = phi_p ** 2 + cp * cp * (1.0 + theta_p) ** 2 + 3.0 * cp * cp * ct * ct - 1.0
        outer = np.cumsum((self.masses_kg * s_rest)[::-1])[::-1]
        ten = np.maximum(tension_sub_n + self.omega_rad_s ** 2 * lam * (outer - self.mass_sub_kg * length_m), 0.0)
        s = np.cumsum(rest * (1.0 + ten / self.ea_n))
        rhat = np.array([-cp * ct, -cp * st, sp])
        d_theta = np.array([cp * st, -cp * ct, 0.0])
        d_phi = np.array([sp * ct, sp * st, cp])
        pos = s[:, None] * rhat
        # the reel pays out at the main body: every bead moves outward with l'
        vel = s[:, None] * (d_theta * theta_p + d_phi * phi_p) + length_p * rhat
        return np.concatenate([pos.ravel(), vel.ravel(), [0.0]])

    def bowed_state(self, y: np.ndarray, psi: float, rho_kg_m3: float, kappa: float, rest_rate: float,
                    tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """``y`` with the beads moved to their quasi-static equilibrium about the same chord: a bowed start.

        The chord's direction and every velocity stay those of ``y`` (the rigid model's start); the positions
        of beads 1..N-1 and the subsatellite's distance along the chord solve (B1) with zero acceleration
        (the subsatellite's along the chord only) under the gravity, the tensions and the drag at ``psi``
        (density ``rho_kg_m3``, inverse scale height ``kappa``), by Newton on the position block of the
        Jacobian (drag left out of it: the iteration converges linearly at the small ratio of the drag slope
        to the tension stiffness) until the largest acceleration falls below ``tol`` times the gravity-gradient
        scale 3 l (rad^-2 m) or stops halving (the best iterate is returned): the rounding of the stiff
        elastic forces (EA / (L m omega^2) times the spacing of doubles at l, ~1e-3 rad^-2 m for 0.5 mm
        Dyneema, N = 20) is a floor.  A straight start is not in equilibrium under a distributed drag: it
        would excite the transverse string modes (n pi / l sqrt(T / lambda), tens of omega), whose undamped
        ringing the integrator would have to follow for the whole run; letting the subsatellite's distance
        follow the bow keeps the tension (the axial modes) at rest too.
        """
        n = self.n
        if n < 2:
            return y.copy()
        y = y.copy()
        total = float(np.sum(self.rest_lengths(self.rest0_m * n)))
        rest = self.rest_lengths(total)
        damp = self.damping(rest)
        inv_m = 1.0 / self.masses_kg
        wy, wz_amp, u_off = self.wind
        out = np.empty(6 * n + 1)
        jac = np.empty((6 * n + 1, 6 * n + 1))
        inner = np.arange(3 * (n - 1))
        sub = np.arange(3 * (n - 1), 3 * n)
        u = y[sub] / np.linalg.norm(y[sub])
        scale = 3.0 * total
        k = 3 * (n - 1)
        mat = np.empty((k + 1, k + 1))
        best, best_y, stalled = math.inf, y, 0
        for _ in range(max_iter):
            _rhs(psi, y, n, self.radius_m, inv_m, self.mass_sub_kg / self.masses_kg[-1], rest, rest_rate, self.ea_n,
                 damp, self.omega_rad_s, self.drag_scale_m_per_rho * rho_kg_m3, self.tether_drag_per_rho * rho_kg_m3,
                 kappa, wy, wz_amp, u_off, self.hill, out)
            res = np.concatenate([out[3 * n + inner], [u @ out[3 * n + sub]]])
            size = float(np.max(np.abs(res)))
            if size < best:
                stalled = stalled + 1 if size > 0.5 * best else 0
                best, best_y = size, y.copy()
            else:
                stalled += 1
            if size < tol * scale or stalled >= 3:
                break
            _jac(y, n, self.radius_m, inv_m, rest, rest_rate, self.ea_n, damp, self.omega_rad_s, self.hill, jac)
            mat[:k, :k] = jac[np.ix_(3 * n + inner, inner)]
            mat[:k, k] = jac[np.ix_(3 * n + inner, sub)] @ u
            mat[k, :k] = u @ jac[np.ix_(3 * n + sub, inner)]
            mat[k, k] = u @ jac[np.ix_(3 * n + sub, sub)] @ u
            dx = np.linalg.solve(mat, res)
            y[inner] -= dx[:k]
            y[sub] -= dx[k] * u
        return best_y

    def jacobi(self, y: np.ndarray, rest: np.ndarray) -> float:
        """(B3) in J (kg m^2 / s^2), constant length."""
        n = self.n
        pos = y[:3 * n].reshape(n, 3)
        vel = y[3 * n:6 * n].reshape(n, 3)
        big_r = self.radius_m
        x, yy, z = pos[:, 0], pos[:, 1], pos[:, 2]
        eps = (2.0 * x + (x * x + yy * yy + z * z) / big_r) / big_r
        pot = -big_r * x - 0.5 * (x * x + yy * yy) - big_r * big_r * np.expm1(-0.5 * np.log1p(eps))
        if self.hill:
            pot = -1.5 * x * x + 0.5 * z * z
        om2 = self.omega_rad_s ** 2
        kin = 0.5 * np.sum(vel * vel, axis=1)
        seg = np.diff(np.vstack([np.zeros(3), pos]), axis=0)
        e = np.linalg.norm(seg, axis=1) - rest
        elastic = np.sum(np.where(e > 0.0, self.ea_n * e * e / (2.0 * rest), 0.0))
        return float(np.sum(self.masses_kg * (kin + pot)) * om2 + elastic)


def jacobi(model: BeadModel, y: np.ndarray, rest: np.ndarray) -> float:
    """(B3) of ``y`` (J); see :meth:`BeadModel.jacobi`."""
    return model.jacobi(y, rest)


@dataclass
class BeadRun:
    """Samples of a bead run: the chord at every step end, the bead shape at the end, the events."""

    psi: np.ndarray
    chord: np.ndarray
    """(samples, 6): theta, theta', phi, phi', l, l' of the chord."""
    tension_n: np.ndarray
    """Tension of the subsatellite's segment at every sample, N."""
    states: np.ndarray
    """(samples, 6 N + 1) bead states (positions m, velocities m/rad, damping work J)."""
    rest_m: np.ndarray
    """Rest length of the whole tether at every sample, m."""
    crossings: list[tuple[float, float, float]]
    """(psi, theta target, theta') of every horizontal crossing of the chord."""
    slack_samples: int
    """Samples with at least one slack segment."""
    rhs_calls: int
    steps: int = 0
    """Accepted steps of the compiled integrator (0 for scipy's)."""
    rejected: int = 0
    """Rejected steps (error or Newton) of the compiled integrator."""


def _rigid_tension_n(sim: Any, la: float, lb: float) -> float:
    """Eq. (E3) of the rigid model at the start of ``sim`` (N): the subsatellite's quasi-static tension."""
    from tether_sim.core.integrators import extended

    a, b = sim.schedule.intervals()
    q = sim.step_q(sim.psi_start, sim.psi_start, sim.model.step_density(float(a[0]), float(b[0])), la, lb)
    y = np.array([sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, sim.length_start_m])
    return float(extended.tension_scaled(0.0, y, q)) * sim.config.tension_scale_n_per_m


def _rest_total(total_a: float, la: float, lb: float, t: float, a: float) -> float:
    """Rest length of the whole tether at ``t`` on a step that starts at ``a`` with ``total_a`` (m)."""
    return total_a * math.exp(lb * (t - a)) if lb != 0.0 else total_a + la * (t - a)


class _Arc:
    """(B1)-(B2) on one step for solve_ivp: right-hand side, sparse Jacobian, the chord's crossing event."""

    def __init__(self, model: BeadModel, a: float, la: float, lb: float, total_a: float, rho: float, kappa: float,
                 buf: np.ndarray, jbuf: np.ndarray) -> None:
        self.model, self.a, self.la, self.lb, self.total_a = model, a, la, lb, total_a
        self.rho, self.kappa, self.buf, self.jbuf = rho, kappa, buf, jbuf
        self.inv_m, self.ratio = 1.0 / model.masses_kg, model.mass_sub_kg / model.masses_kg[-1]
        self.calls = 0

    def fun(self, t: float, yy: np.ndarray) -> np.ndarray:
        """dy/dPsi at ``t``, with the step's density and kappa held."""
        m, n, r = self.model, self.model.n, self.rho
        self.calls += 1
        tot = _rest_total(self.total_a, self.la, self.lb, t, self.a)
        rest = m.rest_lengths(tot)
        wy, wz_amp, u_off = m.wind
        _rhs(t, yy, n, m.radius_m, self.inv_m, self.ratio, rest, self.lb * tot if self.lb != 0.0 else self.la,
             m.ea_n, m.damping(rest), m.omega_rad_s, m.drag_scale_m_per_rho * r, m.tether_drag_per_rho * r,
             self.kappa, wy, wz_amp, u_off, m.hill, self.buf)
        return self.buf.copy()

    def jac(self, t: float, yy: np.ndarray) -> csc_matrix:
        """The Jacobian of :meth:`fun` in y, sparse (SuperLU, no multithreaded dense LU on a shared machine)."""
        m, la, lb = self.model, self.la, self.lb
        tot = _rest_total(self.total_a, la, lb, t, self.a)
        rest = m.rest_lengths(tot)
        _jac(yy, m.n, m.radius_m, self.inv_m, rest, lb * tot if lb != 0.0 else la, m.ea_n, m.damping(rest),
             m.omega_rad_s, m.hill, self.jbuf)
        return csc_matrix(self.jbuf)

    def radial(self, t: float, yy: np.ndarray) -> float:
        """The subsatellite's radial x: the chord crosses the horizontal where it is 0."""
        return float(yy[3 * self.model.n - 3])


def segment_tensions(model: BeadModel, y: np.ndarray, total_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(length m, elastic tension N (B2 without the dashpot; 0 when slack)) of every segment, main body first."""
    rest = model.rest_lengths(total_m)
    length = segment_lengths(y, model.n)
    return length, np.maximum(0.0, model.ea_n * (length - rest) / rest)


def unwrap(theta_prev: float, theta: float) -> float:
    """``theta`` (rad) moved by whole turns to the branch nearest ``theta_prev`` (unchanged when it is nearest)."""
    return theta + math.tau * round((theta_prev - theta) / math.tau)


def crossing_target(theta_prev: float, y: np.ndarray, n: int) -> tuple[float, float]:
    """(the horizontal theta = pi/2 + k pi the chord of ``y`` crosses, its theta'), unwrapped from ``theta_prev``."""
    th, thp = chord(y, n)[:2]
    th = unwrap(theta_prev, th)
    return 0.5 * math.pi + math.pi * round((th - 0.5 * math.pi) / math.pi), thp


def step_kappas(sim: Any) -> np.ndarray:
    """1/H of every step of the run's schedule (1/m), as :func:`integrate` and the Stepper take them."""
    pa, pb = sim.schedule.intervals()
    return np.asarray(sim._kappa(0.5 * (pa + pb)), dtype=float)


@dataclass
class Carry:
    """What one bead step hands the next (:func:`advance`): step size, controller memory, the last polynomial."""

    state: np.ndarray
    y_prev: np.ndarray
    q_prev: np.ndarray
    ev_t: np.ndarray
    ev_y: np.ndarray
    stats: np.ndarray
    """Accepted steps, rejected steps, right-hand sides, factorisations so far."""

    @classmethod
    def new(cls, n: int) -> Carry:
        """The carry of a run's first step (start step 1e-4 rad)."""
        from tether_sim.core.integrators import beads_radau

        state, y_prev, q_prev = beads_radau.new_carry(n)
        return cls(state, y_prev, q_prev, np.empty(64), np.empty((64, 6 * n + 1)), np.zeros(4, dtype=np.int64))

METHODS = ("radau", "scipy")
"""Integrators of :func:`integrate`: the compiled Radau IIA of :mod:`tether_sim.core.integrators.beads_radau`
(the run's), scipy's Radau with the same analytic Jacobian (sparse LU; the independent reference)."""

MAX_STEPS_PER_STEP = 5_000_000
"""Integrator steps one schedule step may take before the compiled integrator gives up."""


def integrate(model: BeadModel, sim: Any, max_events: int = 10000, rtol: float = RTOL, atol_m: float = ATOL_M,
              method: str = "radau", start: str = "bowed") -> BeadRun:
    """Integrate (B1)-(B2) over the run of ``sim`` step by step of its schedule, sampling at step ends.

    Each step holds the density of the library's rule (the value at its midpoint) and its 1/H, and is one
    call of :func:`advance` with the carry of the step before: the very arithmetic of a lockstep run
    (:class:`tether_sim.core.stepper.Stepper`), so both give the same bits.  ``method``: one of
    :data:`METHODS`; ``start``: ``bowed`` (the inner beads in quasi-static equilibrium, see
    :meth:`BeadModel.bowed_state`) or ``straight`` (:meth:`BeadModel.initial_state`).
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, not {method!r}")
    n = model.n
    pa, pb = sim.schedule.intervals()
    rho_steps = sim._step_densities(pa, pb)
    kappa_steps = step_kappas(sim)
    total = sim.length_start_m
    y = start_state(model, sim, start)
    out_psi, out_y, out_rest = [sim.psi_start], [y.copy()], [total]
    crossings: list[tuple[float, float, float]] = []
    theta_prev = chord(y, n)[0]
    carry = Carry.new(n)
    bufs = (np.empty(6 * n + 1), np.empty((6 * n + 1, 6 * n + 1)))
    calls = 0
    for k in range(pa.size):
        a, b = float(pa[k]), float(pb[k])
        la, lb = sim.law_coefficients(a)
        if method == "scipy":
            y, total_b, events, c = _scipy_step(model, y, a, b, float(rho_steps[k]), float(kappa_steps[k]), la, lb,
                                                total, rtol, atol_m, bufs)
        else:
            y, total_b, events, c = advance(model, y, a, b, float(rho_steps[k]), float(kappa_steps[k]), la, lb,
                                            total, carry, rtol, atol_m)
        calls += c
        for te, ye in events:
            if len(crossings) < max_events:
                crossings.append((te, *crossing_target(theta_prev, ye, n)))
        total = total_b
        out_psi.append(b)
        out_y.append(y)
        out_rest.append(total)
        theta_prev = unwrap(theta_prev, chord(y, n)[0])
    states = np.array(out_y)
    chords = np.array([chord(st, n) for st in states])
    th = chords[:, 0]
    for i in range(1, th.size):  # unwrapped sample by sample, as the Stepper does
        th[i] = unwrap(th[i - 1], th[i])
    ten = np.array([segment_tensions(model, st, r)[1][-1] for st, r in zip(states, out_rest)])
    slack = sum(int(np.any(segment_lengths(st, n) <= model.rest_lengths(r))) for st, r in zip(states, out_rest))
    run = BeadRun(np.array(out_psi), chords, ten, states, np.array(out_rest), crossings, slack, calls)
    run.steps, run.rejected = int(carry.stats[0]), int(carry.stats[1])
    return run


def start_state(model: BeadModel, sim: Any, start: str = "bowed", rho_kg_m3: float | None = None,
                kappa: float | None = None) -> np.ndarray:
    """The state :func:`integrate` starts ``sim`` from (positions m, velocities m/rad, damping work J).

    ``start``: ``bowed`` (:meth:`BeadModel.bowed_state` under the density ``rho_kg_m3`` and inverse scale
    height ``kappa``, by default those of the run's first step) or ``straight`` (:meth:`BeadModel.initial_state`).
    """
    la0, lb0 = sim.law_coefficients(sim.psi_start)
    total = sim.length_start_m
    y = model.initial_state(sim.theta_start, sim.theta_prime_start, sim.phi_start, sim.phi_prime_start, total,
                            la0 + lb0 * total, _rigid_tension_n(sim, la0, lb0))
    if start == "straight":
        return y
    if start != "bowed":
        raise ValueError(f"start must be bowed or straight, not {start!r}")
    if rho_kg_m3 is None or kappa is None:
        pa, pb = sim.schedule.intervals()
        rho_kg_m3 = float(sim._step_densities(pa[:1], pb[:1])[0]) if rho_kg_m3 is None else rho_kg_m3
        kappa = float(sim._kappa(0.5 * (pa[:1] + pb[:1]))[0]) if kappa is None else kappa
    return model.bowed_state(y, sim.psi_start, rho_kg_m3, kappa, la0 + lb0 * total)


def advance(model: BeadModel, y: np.ndarray, psi_a: float, psi_b: float, rho_kg_m3: float, kappa: float, la: float,
            lb: float, total_a: float, carry: Carry | None = None, rtol: float = RTOL,
            atol_m: float = ATOL_M) -> tuple[np.ndarray, float, list[tuple[float, np.ndarray]], int]:
    """(B1)-(B2) from Psi ``psi_a`` to ``psi_b`` with the density and 1/H held (one step of a run).

    The length law l' = la + lb l runs from the rest length ``total_a`` (m).  ``carry``: the :class:`Carry` of
    the run's step before (updated; None: a first step).  Returns (state at ``psi_b``, rest length there m,
    [(Psi, state) of every horizontal crossing of the chord], right-hand-side calls).
    """
    from tether_sim.core.integrators import beads_radau

    c = Carry.new(model.n) if carry is None else carry
    calls0 = int(c.stats[2])
    yb = np.array(y, dtype=float)
    par = model.step_parameters(psi_a, la, lb, total_a, rho_kg_m3, kappa)
    status, n_ev = beads_radau.advance_step(yb, psi_a, psi_b, model.n, par, 1.0 / model.masses_kg,
                                            model.reduced_masses(), model.hill, rtol, atol_m, MAX_STEPS_PER_STEP,
                                            c.state, c.y_prev, c.q_prev, c.ev_t, c.ev_y, c.stats)
    if status != beads_radau.STATUS_OK:
        _fail(psi_a, "step size too small" if status == beads_radau.STATUS_STEP_TOO_SMALL else "too many steps")
    events = [(float(c.ev_t[i]), c.ev_y[i].copy()) for i in range(min(n_ev, c.ev_t.size))]
    return yb, _rest_total(total_a, la, lb, psi_b, psi_a), events, int(c.stats[2]) - calls0


def _scipy_step(model: BeadModel, y: np.ndarray, a: float, b: float, rho: float, kappa: float, la: float, lb: float,
                total_a: float, rtol: float, atol: float,
                bufs: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, float, list[tuple[float, np.ndarray]], int]:
    """:func:`advance` by scipy's Radau (the independent reference; no carry: each step starts afresh)."""
    from scipy.integrate import solve_ivp  # here: scipy.integrate costs about 1 s of every run's start-up

    arc = _Arc(model, a, la, lb, total_a, rho, kappa, *bufs)
    sol = solve_ivp(arc.fun, (a, b), y, method="Radau", t_eval=[b], events=arc.radial, rtol=rtol, atol=atol,
                    jac=arc.jac)
    if sol.status != 0:
        _fail(float(sol.t[-1]), str(sol.message))
    events = [(float(te), np.array(ye)) for te, ye in zip(sol.t_events[0], sol.y_events[0])]
    return np.array(sol.y[:, -1]), _rest_total(total_a, la, lb, b, a), events, arc.calls


def _fail(psi: float, why: str) -> None:
    from tether_sim.core.results import IntegrationError
    raise IntegrationError(f"the bead tether's integration failed in the step from Psi = {psi:.6g}: {why}")
