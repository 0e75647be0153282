"""The step schedule of a run: the published sample grid (plain floats and numpy, no ROS).

A run's true anomaly Psi goes from ``psi_start`` to ``psi_end`` through a
list of edges: the start, every switch of the run (shadow entries and exits,
the instant the length law reaches its limit), the end.  Every arc between
two edges is cut into equal steps no longer than ``step_deg``
(:func:`steps_in`), so no step straddles a switch and the density of a step
is that of one arc (Eq. 1 with a piecewise-constant C_i).  Step ``j`` of an
arc ``[a, b]`` of ``n`` steps runs from ``a + j h`` to ``a + (j + 1) h``
(``h = (b - a) / n``), the last one ending exactly at ``b``.

:class:`Schedule` is that grid: edges, step count, step k's interval, and
snapping a Psi (rebuilt from a ROS time stamp) onto it.  The library run, the
:class:`~tether_sim.core.stepper.Stepper`, the control laws and the simulator
node all read it; the compiled kernels (:mod:`tether_sim.core.integrators`)
step the same grid with the compiled rule below (:func:`arc_steps`).

The paper's model switches at +-psi1 (Eq. 5, Fig. 2): :meth:`Schedule.paper`
finds its edges one arc at a time with :func:`next_switch`, exactly as the
Taylor kernel does.  The extended model's switches come from the orbit
geometry (:meth:`Schedule.between`).  A Psi within SNAP of a switch belongs to
the arc that starts there (the paper's half-open intervals).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from tether_sim.config.run_config import RunConfig
from tether_sim.core.density import needs_geometry, run_span
from tether_sim.core.orbit import OrbitGeometry
from tether_sim.core.physics import SNAP, TWO_PI, TetherConfig
from tether_sim.core.tether import TetherPhysics

__all__ = ["Schedule", "next_switch", "steps_in", "arc_steps", "arc_counts", "paper_edges", "SNAP_TOLERANCE_RAD",
           "is_extended", "length_limit_psi", "run_schedule"]

SNAP_TOLERANCE_RAD = 1e-9
"""How close a Psi must be to a grid point to be snapped onto it (a 1 ns stamp at omega ~ 1e-3 rad/s: ~1e-12)."""


@njit(cache=True)
def next_switch(psi: float, psi1: float) -> float:
    """The first day/night switch angle of the paper's shadow after ``psi`` (a switch within SNAP counts as passed)."""
    x = (psi + psi1) % TWO_PI
    if x > TWO_PI - SNAP:  # on the start of day (from below)
        x -= TWO_PI
    if x < 2.0 * psi1 - SNAP:
        return psi - x + 2.0 * psi1
    return psi - x + TWO_PI


@njit(cache=True)
def steps_in(arc: float, step: float) -> int:
    """Steps of an arc cut into equal steps <= ``step`` (at least one): the schedule rule of every run."""
    return max(int(math.ceil(arc / step * (1.0 - 1e-12))), 1)


@njit(cache=True)
def arc_steps(psi: float, psi_end: float, psi1: float, step: float) -> tuple[float, int]:
    """End of the paper's arc holding ``psi`` (capped at ``psi_end``) and its equal step count."""
    b = min(next_switch(psi, psi1), psi_end)
    return b, steps_in(b - psi, step)


@njit(cache=True)
def arc_counts(edges: np.ndarray, step: float) -> np.ndarray:
    """:func:`steps_in` of every arc between consecutive ``edges``."""
    out = np.empty(max(edges.shape[0] - 1, 0), dtype=np.int64)
    for i in range(out.shape[0]):
        out[i] = steps_in(edges[i + 1] - edges[i], step)
    return out


@njit(cache=True)
def paper_edges(psi0: float, psi_end: float, psi1: float) -> np.ndarray:
    """Edges of the paper's schedule from ``psi0`` to ``psi_end``: the start, then each arc's end in turn."""
    n = 1
    psi = psi0
    while psi < psi_end - SNAP:
        psi = min(next_switch(psi, psi1), psi_end)
        n += 1
    out = np.empty(n)
    out[0] = psi = psi0
    for i in range(1, n):
        psi = min(next_switch(psi, psi1), psi_end)
        out[i] = psi
    return out


class Schedule:
    """The sample grid of one run: arcs between ``edges``, each cut into equal steps <= ``step_rad``.

    >>> import math
    >>> s = Schedule([0.0, 1.0, 2.5], math.radians(30.0))
    >>> s.n_steps, s.interval(2)
    (5, (1.0, 1.5))
    >>> s.snap(1.5 + 1e-12)
    1.5
    """

    def __init__(self, edges: Sequence[float] | np.ndarray, step_rad: float):
        e = np.array(edges, dtype=float)
        e.setflags(write=False)
        self.edges = e
        """Psi of the start, every switch and the end, rad (increasing)."""
        self.step_rad = float(step_rad)
        """Longest step, rad (step_deg)."""
        self._edges: list[float] = e.tolist()
        counts = arc_counts(e, self.step_rad)
        self.counts: list[int] = counts.tolist()
        """Equal steps of every arc."""
        self._first: list[int] = [0, *np.cumsum(counts).tolist()]
        self._arc = 0
        self._intervals: tuple[np.ndarray, np.ndarray] | None = None

    @classmethod
    def paper(cls, psi_start: float, psi_end: float, psi1: float, step_rad: float) -> Schedule:
        """The paper model's grid: switches at -psi1 and psi1 every orbit (Eq. 5), edges as the kernel finds them."""
        return cls(paper_edges(psi_start, psi_end, psi1), step_rad)

    @classmethod
    def of_run(cls, cfg: RunConfig) -> Schedule:
        """The grid of the run ``cfg`` configures (what :attr:`Simulation.schedule` holds), from the configuration."""
        geometry, psi_start, psi_end = run_span(cfg)
        return run_schedule(cfg, TetherConfig.from_params(cfg), geometry, psi_start, psi_end)

    @classmethod
    def between(cls, psi_start: float, psi_end: float, switches: Sequence[float] | np.ndarray,
                step_rad: float) -> Schedule:
        """The grid from ``psi_start`` to ``psi_end`` cut at every switch more than SNAP inside the run."""
        sw = np.asarray(switches, dtype=float)
        sw = np.unique(sw[(sw > psi_start + SNAP) & (sw < psi_end - SNAP)])
        return cls(np.concatenate([[psi_start], sw, [psi_end]]), step_rad)

    @property
    def psi_start(self) -> float:
        """Orbit angle of the first edge, rad."""
        return self._edges[0]

    @property
    def psi_end(self) -> float:
        """Orbit angle of the last edge, rad."""
        return self._edges[-1]

    @property
    def switches(self) -> np.ndarray:
        """The inner edges (the switches the grid is cut at), rad."""
        return self.edges[1:-1]

    @property
    def n_steps(self) -> int:
        """Steps of the whole run (a run records ``n_steps + 1`` samples: the initial state and every step end)."""
        return self._first[-1]

    def arc(self, i: int) -> tuple[float, float, int, float]:
        """(start, end, steps, step) of arc ``i``."""
        a, b, n = self._edges[i], self._edges[i + 1], self.counts[i]
        return a, b, n, (b - a) / n

    def arc_index(self, psi: float) -> int:
        """The arc holding a step that starts at ``psi`` (clipped to the first and last arcs)."""
        return min(max(bisect.bisect_right(self._edges, psi + SNAP) - 1, 0), max(len(self.counts) - 1, 0))

    def first_step(self, i: int) -> int:
        """Index of the first step of arc ``i``."""
        return self._first[i]

    def arc_of_step(self, k: int) -> int:
        """The arc holding step ``k``."""
        f = self._first
        i = self._arc
        if not f[i] <= k < f[i + 1]:  # not the arc of the last call (steps are asked for in order)
            i = self._arc = bisect.bisect_right(f, k) - 1
        return i

    def interval(self, k: int) -> tuple[float, float]:
        """(psi at the start, psi at the end) of step ``k`` (0-based), rad."""
        i = self.arc_of_step(k)
        a, b, n, h = self.arc(i)
        j = k - self._first[i]
        return a + j * h, (b if j + 1 == n else a + (j + 1) * h)

    def arc_step(self, k: int) -> float:
        """The equal step (b - a) / n of the arc holding step ``k``, rad (the Taylor kernel's step width)."""
        return self.arc(self.arc_of_step(k))[3]

    def intervals(self) -> tuple[np.ndarray, np.ndarray]:
        """(psi_a, psi_b) of every step, as arrays (the same values as :meth:`interval`)."""
        if self._intervals is None:
            a_parts: list[np.ndarray] = [np.empty(0)]
            b_parts: list[np.ndarray] = [np.empty(0)]
            for i in range(len(self.counts)):
                a, b, n, h = self.arc(i)
                pts = a + h * np.arange(n + 1)
                pts[-1] = b
                a_parts.append(pts[:-1])
                b_parts.append(pts[1:])
            pa, pb = np.concatenate(a_parts), np.concatenate(b_parts)
            pa.setflags(write=False)
            pb.setflags(write=False)
            self._intervals = (pa, pb)
        return self._intervals

    def steps_to(self, psi: float, target: float) -> int:
        """Steps from ``psi`` to ``target`` when ``target`` ends the current arc, else ~(target - psi) / step."""
        a, b, n, h = self.arc(self.arc_index(psi))
        if abs(b - target) < SNAP_TOLERANCE_RAD:
            return max(n - int(round((psi - a) / h)), 0)
        return max(int(math.ceil((target - psi) / self.step_rad * (1.0 - 1e-12))), 0)

    def snap(self, psi: float) -> float:
        """The grid point within SNAP_TOLERANCE_RAD of ``psi`` (a Psi rebuilt from a stamp), else ``psi``."""
        if not self.counts:
            return psi
        a, b, n, h = self.arc(self.arc_index(psi))
        j = int(round((psi - a) / h))
        x = b if j >= n else a + j * h
        return x if abs(x - psi) < SNAP_TOLERANCE_RAD else psi


def is_extended(cfg: RunConfig, tether: TetherConfig) -> bool:
    """True when the run needs the extended model (reel rate, out-of-plane motion, co-rotating air, orbit
    geometry beyond the paper's, a tether with mass or drag of its own); False: the paper's model and its
    Taylor kernel."""
    return bool(cfg.length_rate_m_s != 0.0 or math.radians(cfg.initial_phi_deg) != 0.0
                or cfg.initial_phi_rate_rad_s / tether.omega_rad_s != 0.0 or cfg.corotating_atmosphere
                or needs_geometry(cfg) or TetherPhysics.from_params(cfg, tether.orbit_radius_m).active)


def length_limit_psi(cfg: RunConfig, psi_start: float, omega_rad_s: float) -> float:
    """Psi at which the scenario's length law reaches its limit, rad (inf: never)."""
    rate = cfg.length_rate_m_s
    if rate == 0.0:
        return math.inf
    target = cfg.length_max_m if rate > 0 else cfg.length_min_m
    l0 = cfg.tether_length_m
    if cfg.length_law == "rate":
        return float(psi_start + (target - l0) / (rate / omega_rad_s))
    return float(psi_start + math.log(target / l0) / (rate / l0 / omega_rad_s))


def run_schedule(cfg: RunConfig, tether: TetherConfig, geometry: OrbitGeometry, psi_start: float,
                 psi_end: float) -> Schedule:
    """The grid of a run: the paper's switches (Eq. 5) for the paper's model, else the orbit geometry's shadow
    entries and exits and the length law's limit."""
    step = math.radians(cfg.step_deg)
    omega = tether.omega_rad_s
    if not is_extended(cfg, tether):
        return Schedule.paper(psi_start, psi_end, tether.shadow[0], step)
    switches = np.concatenate([geometry.switches(psi_start, psi_end), [length_limit_psi(cfg, psi_start, omega)]])
    return Schedule.between(psi_start, psi_end, switches, step)
