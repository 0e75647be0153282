"""One configured run of the library: :class:`Simulation`.

>>> from tether_sim.core.simulation import Simulation
>>> sim = Simulation.from_scenario("paper_fig4")
>>> result = sim.run()
>>> round(result.first_crossing.orbit, 4)
8.5806

A run, its step-by-step :class:`~tether_sim.core.stepper.Stepper` and the
batch of :mod:`tether_sim.core.batch` use the same schedule
(:mod:`tether_sim.core.schedule`: arcs between switches cut into equal
intervals no longer than ``step_deg``: the samples) and the same density rule
(the density at an interval's midpoint, :meth:`DensityModel.step_density`);
the results are the classes of :mod:`tether_sim.core.results`.  The paper's
model (constant length, in-plane, paper drag) is integrated by the
Taylor-series kernel of :mod:`tether_sim.core.integrators.taylor`: with a
two-level density in adaptive steps cut at the switches, the samples taken
from the steps' polynomials; with a smooth blend one step per interval.  The
extended model (equations E1-E3 of :mod:`tether_sim.core.integrators.extended`:
a reel law, out-of-plane motion) with a two-level density takes adaptive Taylor
steps (cut at the switches and the length limit, samples from the steps'
polynomials) up to the step where the tension reaches 0: those of
:mod:`tether_sim.core.integrators.extended_taylor` with the paper's drag, those
of :mod:`tether_sim.core.integrators.rigid_tether_taylor` in the orbit plane
with the tether's mass, its drag or the density at the subsatellite's altitude;
that step and the rest, and every other run (out-of-plane motion with those
tether terms, an out-of-plane wind, a smooth blend, a density per step), take
the RK8 steps of :mod:`tether_sim.core.integrators.extended`
(:attr:`Simulation.taylor_kernel`).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from types import ModuleType
from typing import Any

import numpy as np

from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.core.density import DensityModel, inverse_scale_height, make_model, run_span
from tether_sim.core.derived import derived_quantities
from tether_sim.core.integrators import extended as dynamics
from tether_sim.core.integrators import extended_taylor, rigid_tether_taylor, taylor_run
from tether_sim.core.integrators import taylor as kernels
from tether_sim.core.physics import TWO_PI, TetherConfig, steady_angle
from tether_sim.core.results import Crossing, IntegrationError, SimResult, SlackEvent, State
from tether_sim.core.schedule import Schedule, is_extended, length_limit_psi, next_switch, run_schedule
from tether_sim.core.stepper import Stepper
from tether_sim.core.tether import TetherPhysics
from tether_sim.core.validity import MIN_SUBSATELLITE_ALTITUDE_M, check_taut_above_ground
from tether_sim.errors import ParameterError

__all__ = ["Simulation", "MAX_SAMPLES", "MIN_SUBSATELLITE_ALTITUDE_M", "MAX_EXTENDED_STEPS"]

MAX_SAMPLES = 20_000_000
"""Largest number of recorded samples a run may ask for (160 MB per array); more is a ParameterError."""
MAX_EXTENDED_STEPS = 2_000_000
"""Largest schedule of the extended model (about 1 GB of state, schedule and parameters at the limit)."""


class Simulation:
    """One configured run: tether, orbit, density model, initial state and step.

    Parameters
    ----------
    params : mapping
        Schema values (see :mod:`tether_sim.config.schema`); missing keys take defaults.
    model : DensityModel, optional
        A density model to use instead of the one named in ``params``.
    """

    def __init__(self, params: RunConfig | Mapping[str, Any], model: DensityModel | None = None):
        cfg = self.params = RunConfig.from_mapping(params)  # validated once, here at the library's boundary
        self.config = TetherConfig.from_params(cfg)
        self.model = model if model is not None else make_model(cfg)
        self.psi1, self.psi2 = self.config.shadow
        # Name the knob the user turned: the densities of nrlmsis come from altitude and solar activity.
        day, night = ("rho_day_kg_m3", "rho_night_kg_m3") if self.model.name != "nrlmsis" else (
            "nrlmsis day density (set by altitude_km, f107_sfu, f107a_sfu, ap)",
            "nrlmsis night density (set by altitude_km, f107_sfu, f107a_sfu, ap)")
        # C_i < 3 (a steady angle exists) is needed by the paper's model and to derive theta_01; a run with a
        # reel rate or out-of-plane motion and an explicit initial theta may start where drag wins (deployment)
        free = math.isfinite(cfg.initial_theta_deg) and bool(
            cfg.length_rate_m_s != 0.0 or cfg.initial_phi_deg != 0.0 or cfg.initial_phi_rate_rad_s != 0.0)
        check = self.config.drag_parameter if free else None
        self.c_day = check(self.model.rho_day) if check else self.config.check_density(self.model.rho_day, day)
        self.c_night = check(self.model.rho_night) if check else self.config.check_density(
            self.model.rho_night, night)
        self.geometry, self.psi_start, self.psi_end = run_span(cfg)
        self.step_rad = math.radians(cfg.step_deg)
        self._check_size()
        # beyond the paper: length law, out-of-plane motion, orbit, shadow, wind
        self.length_start_m = cfg.tether_length_m
        self.length_min_m, self.length_max_m = cfg.length_min_m, cfg.length_max_m
        if not self.length_min_m <= self.length_start_m <= self.length_max_m:
            raise ParameterError("tether_length_m", f"must lie within [length_min_m, length_max_m] = "
                                 f"[{self.length_min_m:g}, {self.length_max_m:g}] m, got {self.length_start_m:g}")
        self.length_law = cfg.length_law
        self.length_rate_m_s = cfg.length_rate_m_s
        self.phi_start = math.radians(cfg.initial_phi_deg)
        self.phi_prime_start = cfg.initial_phi_rate_rad_s / self.config.omega_rad_s
        self.psi_length_limit = length_limit_psi(cfg, self.psi_start, self.config.omega_rad_s)
        self.corotating = bool(cfg.corotating_atmosphere)
        self.tether = TetherPhysics.from_params(cfg, self.config.orbit_radius_m)
        self.extended = is_extended(cfg, self.config)
        """True when the run needs the extended model (dynamics); False: the paper's Taylor kernel."""
        if self.extended:
            steps = (self.psi_end - self.psi_start) / self.step_rad
            if steps > MAX_EXTENDED_STEPS:
                raise ParameterError("step_deg", f"with orbits = {cfg.orbits:g} asks for {steps:.3g} steps of the "
                                     f"extended model (at most {MAX_EXTENDED_STEPS:.0e}): raise step_deg or lower "
                                     "orbits")
        self.wind: tuple[float, float, float] = (self.geometry.wind(cfg.earth_rotation_rad_s) if self.corotating
                                                 else (1.0, 0.0, 0.0))
        if self.tether.model == "beads" and cfg["tether_linear_density_kg_m"] == 0.0 and cfg["tether_segments"] > 1:
            raise ParameterError("tether_linear_density_kg_m", "must be > 0 for tether_model beads with "
                                 "tether_segments > 1 (massless inner beads have no dynamics)")
        if self.tether.model == "beads" and cfg.length_rate_m_s < 0.0:
            from tether_sim.core.beads import MIN_FIRST_SEGMENT  # the reel takes up the deployer-side segment only
            n_seg = cfg["tether_segments"]
            if cfg.length_min_m < (n_seg - 1 + MIN_FIRST_SEGMENT) * cfg.tether_length_m / n_seg:
                raise ParameterError("length_min_m", f"must be >= {n_seg - 1 + MIN_FIRST_SEGMENT:g} / {n_seg} of "
                                     "tether_length_m for a beads tether taken up (the reel shortens only the "
                                     "deployer-side segment)")
        # theta_0 of the initial arc: C at the middle of the arc the run starts on (the day arc's centre for the
        # paper's start), so a smooth blend centred on the start switch does not halve the start density
        if self.extended:
            sw = self.schedule.switches
            first_end = float(sw[0]) if sw.size else self.psi_end
        else:
            first_end = float(next_switch(self.psi_start, self.psi1))
        c0 = self.drag_parameter_at(0.5 * (self.psi_start + first_end))
        if math.isnan(cfg.initial_theta_deg) and c0 >= 3.0:
            raise ParameterError("initial_theta_deg", f"NaN asks for the steady angle of the initial arc, but its "
                                 f"C = {c0:.4g} >= 3 has none: give initial_theta_deg")
        self.theta_start = steady_angle(c0) if math.isnan(cfg.initial_theta_deg) else math.radians(
            cfg.initial_theta_deg)
        if self.tether.active and math.isnan(cfg.initial_theta_deg):  # (4') of core/tether.py
            mid = 0.5 * (self.psi_start + first_end)
            try:
                self.theta_start = self.tether.steady_angle(c0, self.model.density(mid), self.length_start_m,
                                                            float(self._kappa(np.array([mid]))[0]))
            except ValueError as exc:
                raise ParameterError("initial_theta_deg", f"NaN asks for the steady angle of the initial arc, "
                                     f"but the tether's drag has none ({exc}): give initial_theta_deg") from None
        self.theta_prime_start = cfg.initial_theta_rate_rad_s / self.config.omega_rad_s
        self.length_room_m = cfg["altitude_km"] * 1000.0 - MIN_SUBSATELLITE_ALTITUDE_M
        """The longest tether the model describes, m: the subsatellite :data:`MIN_SUBSATELLITE_ALTITUDE_M` up."""
        check_taut_above_ground(self)

    def command_floor_reason(self, length_m: float, rate_m_s: float, dt_s: float) -> str | None:
        """Why a commanded reel rate held for ``dt_s`` from ``length_m`` is refused: it would take the tether past
        :attr:`length_room_m` (the subsatellite below :data:`MIN_SUBSATELLITE_ALTITUDE_M`); None when it does not.

        The :class:`Stepper` stops the reel there in any case (as at ``length_max_m``); the ROS simulator refuses
        such a command with this reason."""
        reach = length_m + rate_m_s * dt_s
        if not (rate_m_s > 0.0 and reach > self.length_room_m):
            return None
        return (f"reel rate {rate_m_s:g} m/s would reach l = {reach:.6g} m in the next {dt_s:.3g} s, the "
                f"subsatellite below {MIN_SUBSATELLITE_ALTITUDE_M / 1000:g} km (the model needs "
                f"l <= {self.length_room_m:.6g} m)")

    @classmethod
    def from_scenario(cls, scenario: str | None, **overrides: Any) -> Simulation:
        """From a packaged scenario name or YAML path, with schema-named overrides."""
        return cls(load_scenario(scenario, overrides))

    @functools.cached_property
    def schedule(self) -> Schedule:
        """The run's step schedule (the sample grid every path of this run steps on)."""
        return run_schedule(self.params, self.config, self.geometry, self.psi_start, self.psi_end)

    def _check_size(self) -> None:
        """Refuse a run whose samples would not fit in memory, before any allocation."""
        steps = (self.psi_end - self.psi_start) / self.step_rad
        if not steps < MAX_SAMPLES:
            raise ParameterError("step_deg", f"with orbits = {self.params.orbits:g} asks for {steps:.3g} steps "
                                 f"(at most {MAX_SAMPLES:.0e}): raise step_deg or lower orbits")

    def drag_parameter_at(self, psi: float) -> float:
        """C of the density at true anomaly ``psi`` (a step uses the value at its midpoint, see step_density)."""
        return self.config.drag_parameter(self.model.density(psi))

    # --- length law -----------------------------------------------------------------------------------------
    def law_coefficients(self, psi_a: float) -> tuple[float, float]:
        """(la, lb) of l' = la + lb l (per rad of Psi) for a step starting at ``psi_a``, from the scenario's law."""
        if self.length_rate_m_s == 0.0 or psi_a >= self.psi_length_limit - kernels.SNAP:
            return 0.0, 0.0
        om = self.config.omega_rad_s
        if self.length_law == "rate":
            return self.length_rate_m_s / om, 0.0
        return 0.0, self.length_rate_m_s / self.length_start_m / om

    def switches(self) -> np.ndarray:
        """Every switch of the run inside (psi_start, psi_end) the schedule is cut at, rad."""
        return self.schedule.switches

    def _kappa(self, psi_mid: np.ndarray) -> np.ndarray:
        """1/H of the steps with midpoints ``psi_mid`` (1/m; 0 for drag_altitude main_body)."""
        if not self.tether.at_subsatellite:
            return np.zeros(np.shape(psi_mid))
        return inverse_scale_height(self.params, self.model, psi_mid)

    def step_q(self, psi_a: float, psi_b: float, rho: float, la: float, lb: float) -> np.ndarray:
        """The dynamics parameter vector of a step (drag of density ``rho``, length law la, lb)."""
        if not self.tether.active:
            return dynamics.make_q(la, lb, self.config.drag_scale_m(rho), *self.wind, psi_a)
        kappa = float(self._kappa(np.array([0.5 * (psi_a + psi_b)]))[0])
        return dynamics.make_q(la, lb, self.config.drag_scale_m(rho), *self.wind, psi_a, kappa,
                               self.tether.drag_per_rho * rho, self.tether.mu_per_m)

    def summary(self) -> dict[str, Any]:
        """Derived quantities of the configuration (Eqs. 2-10), for reports and JSON."""
        return derived_quantities(self)

    def _max_samples(self) -> int:
        arcs = 2 * (int(self.params.orbits) + 2)
        return int(math.ceil((self.psi_end - self.psi_start) / self.step_rad)) + arcs + 2

    def run(self, max_crossings: int = 10000, controller: Callable[[State], float] | None = None, *,
            stop_at_first_crossing: bool = False) -> SimResult:
        """Integrate the whole run; every step end is recorded.

        ``controller(state) -> dl/dt`` (m/s), called with the state at the start of every step, commands the
        reel rate held over that step (the arithmetic of :meth:`Stepper.advance` step by step).
        ``stop_at_first_crossing`` (extended model without a controller): end with the step of the first
        crossing of the horizontal (the reel map's question is only whether there is one).
        """
        if self.tether.model == "beads" and controller is None:
            return self._run_beads(max_crossings)
        if controller is not None:
            return self._run_stepper(controller, max_crossings)
        if self.extended:
            return self._run_extended(max_crossings, stop_at_first_crossing)
        m = self._max_samples()
        out = [np.empty(m) for _ in range(3)]
        xs = [np.empty(max_crossings) for _ in range(3)]
        n, nx, _, _, max_abs = taylor_run.run(self.theta_start, self.theta_prime_start, self.psi_start, self.psi_end,
                                           self.psi1, self.c_day, self.c_night, self.model.width_rad, self.step_rad,
                                           True, *out, *xs)
        slack = taylor_run.first_slack(out[0], out[1], out[2], n, self.psi1, self.c_day, self.c_night,
                                       self.model.width_rad)
        if slack[0] >= 0:
            return self._paper_slack_result(out, slack, xs, min(nx, max_crossings))
        psi, theta, w = out[0][:n], out[1][:n], out[2][:n]  # views: the buffers hold n + a few samples
        self._check_finite(theta, w)
        res = SimResult(psi, theta, w, self.config.omega_rad_s, self.psi_start, max_abs_theta=float(max_abs))
        res.crossings = [self._crossing(xs[0][i], xs[1][i], xs[2][i]) for i in range(min(nx, max_crossings))]
        l0 = self.length_start_m
        res.length_m = np.full(n, l0)
        res.length_rate_m_s = np.zeros(n)
        res.tension_fn = lambda: self._paper_tension(psi, theta, w)
        return res

    def _paper_slack_result(self, out: list[np.ndarray], slack: tuple[int, float, float, float, float],
                            xs: list[np.ndarray], nx: int) -> SimResult:
        """A paper-model run cut at its slack event (:func:`taylor_run.first_slack`): the samples up to the step
        that holds it, then the slack point itself, as the extended model's run ends (the rigid tether ends)."""
        k, x, th_s, w_s, max_abs = slack
        psi_s = float(out[0][k] + x)
        keep = k + 1 if x > 0.0 else k  # a step slack at its start: that sample is the event point
        psi = np.append(out[0][:keep], psi_s)
        theta, w = np.append(out[1][:keep], th_s), np.append(out[2][:keep], w_s)
        self._check_finite(theta, w)
        res = SimResult(psi, theta, w, self.config.omega_rad_s, self.psi_start, max_abs_theta=float(max_abs))
        res.crossings = [self._crossing(xs[0][i], xs[1][i], xs[2][i]) for i in range(nx) if xs[0][i] <= psi_s]
        res.length_m = np.full(psi.size, self.length_start_m)
        res.length_rate_m_s = np.zeros(psi.size)
        tension = self._paper_tension(psi, theta, w)
        # the event's tension with the density of the step holding it (what the search used)
        tension[-1] = min(self._paper_tension(out[0][k:k + 2], np.full(2, th_s), np.full(2, w_s))[1], 0.0)
        res.tension_values = tension
        res.slack_events = [self._slack(psi_s, w_s, th_s, self.length_start_m)]
        return res

    def _paper_tension(self, psi: np.ndarray, theta: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Eq. (E3) at the samples of a paper-model run (phi = 0, constant length, the kernel's densities)."""
        n = psi.size
        l0 = self.length_start_m
        # the density of the step ending at each sample (sample 0: the first step's), as the kernel used it
        mid = 0.5 * (np.concatenate([[psi[0]], psi[:-1]]) + psi)
        if n > 1:
            mid[0] = mid[1]
        d0 = self.config.drag_scale_m(self._densities_at(mid))
        return np.asarray(self.config.tension_scale_n_per_m * (
            l0 * ((1.0 + w) ** 2 + 3.0 * np.cos(theta) ** 2 - 1.0) + d0 * np.sin(theta)))

    def _check_finite(self, theta: np.ndarray, w: np.ndarray) -> None:
        if not (np.isfinite(theta).all() and np.isfinite(w).all()):
            bad = int(np.argmin(np.isfinite(theta) & np.isfinite(w)))
            raise IntegrationError(f"the integration diverged (non-finite theta at sample {bad}): lower step_deg "
                                   "or initial_theta_rate_rad_s")

    def _step_densities(self, psi_a: np.ndarray, psi_b: np.ndarray) -> np.ndarray:
        return self._densities_at(0.5 * (psi_a + psi_b))

    def _densities_at(self, mid: np.ndarray) -> np.ndarray:
        """The density model at the step midpoints ``mid``, kg/m^3 (:meth:`DensityModel.step_density`'s values)."""
        dm = self.model
        if type(dm).density is DensityModel.density and type(dm).day_weight is DensityModel.day_weight:
            wgt = np.empty(mid.size)  # the two-level and smooth models: their day_weight compiled, same bits
            kernels.day_weights(mid, dm.psi1, dm.width_rad, wgt)
            return np.asarray(dm.rho_night + (dm.rho_day - dm.rho_night) * wgt)
        return dm.step_density_array(mid)

    def extended_schedule(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(psi_a, psi_b, parameter rows, initial state) of the extended model's compiled run: step i from
        psi_a[i] to psi_b[i] with the row qs[i] (extended.make_q's layout), from (theta, theta', phi, phi', l);
        a function of the configuration, built on the first call and kept (read-only), as :attr:`schedule` is."""
        return self._extended_rows

    @functools.cached_property
    def _extended_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self._build_extended_rows()

    def _build_extended_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        pa, pb = self.schedule.intervals()
        rho = self._step_densities(pa, pb)
        # the parameter rows of step_q / law_coefficients, built at once (the same operations, the same bits)
        qs = np.empty((pa.size, dynamics.NQ))
        active = pa < self.psi_length_limit - kernels.SNAP if self.length_rate_m_s != 0.0 else np.zeros(pa.size, bool)
        la, lb = self.law_coefficients(self.psi_start) if self.length_rate_m_s != 0.0 else (0.0, 0.0)
        qs[:, 0] = np.where(active, la, 0.0)
        qs[:, 1] = np.where(active, lb, 0.0)
        qs[:, 2] = self.config.drag_scale_m(rho)
        qs[:, 3], qs[:, 4], qs[:, 5] = self.wind
        qs[:, 6] = pa
        qs[:, 7] = self._kappa(0.5 * (pa + pb))
        qs[:, 8] = self.tether.drag_per_rho * rho
        qs[:, 9] = self.tether.mu_per_m
        y0 = np.array([self.theta_start, self.theta_prime_start, self.phi_start, self.phi_prime_start,
                       self.length_start_m])
        for a in (qs, y0):
            a.setflags(write=False)
        return pa, pb, qs, y0

    @functools.cached_property
    def extended_taylor(self) -> bool:
        """True when the extended model's run takes the adaptive Taylor steps of :attr:`taylor_kernel`; False:
        the RK8 steps of :mod:`tether_sim.core.integrators.extended`.  The Stepper takes the same steps.  Setting
        it False on a Simulation (before its run or stepper) takes the RK8 steps (a reference, the benchmark's
        baseline)."""
        return self.taylor_kernel is not None

    @functools.cached_property
    def taylor_kernel(self) -> ModuleType | None:
        """The Taylor kernel of an extended run whose parameters are constant on every arc of the schedule (a
        two-level density): :mod:`~tether_sim.core.integrators.extended_taylor` (the paper's drag: no
        out-of-plane wind, no density gradient, a massless tether without drag) or
        :mod:`~tether_sim.core.integrators.rigid_tether_taylor` (in the plane, with the tether's mass, drag and
        the density at the subsatellite's altitude); None: RK8 (beads, and every other extended run)."""
        if not self.extended or self.tether.model == "beads" or self.schedule.n_steps == 0:
            return None
        _, _, qs, y0 = self._build_extended_rows()  # not kept: a Stepper alone (a ROS run) never needs the rows
        if not np.all(self._arc_first_steps[extended_taylor.arc_starts(qs)]):
            return None
        longest = max(self.length_start_m, self.length_max_m if self.length_rate_m_s > 0.0 else 0.0)
        return rigid_tether_taylor.kernel_for(qs, y0, longest)

    @functools.cached_property
    def _arc_first_steps(self) -> np.ndarray:
        """True at every step that starts an arc of the schedule (read-only)."""
        sched = self.schedule
        first = np.zeros(sched.n_steps, dtype=np.bool_)
        first[[sched.first_step(i) for i in range(len(sched.counts)) if sched.counts[i] > 0]] = True
        first.setflags(write=False)
        return first

    def _run_extended(self, max_events: int, stop_on_crossing: bool = False) -> SimResult:
        """The extended model's compiled run over the schedule (the arithmetic of Stepper.advance): adaptive
        Taylor steps (:attr:`extended_taylor`) up to the step where the tension first reaches 0, RK8 steps
        from there (which locate the slack event) and for the models the Taylor steps do not cover."""
        pa, pb, qs, y0 = self.extended_schedule()
        out_y = np.empty((dynamics.NSTATE, pa.size + 1)).T  # by columns: the result's arrays are its views
        out_t = np.empty(pa.size + 1)
        x = [np.empty(max_events), np.empty(max_events, dtype=np.int64), np.empty(max_events),
             np.empty(max_events)]
        max_abs = abs(float(y0[0]))
        events: list[tuple[float, int, float, float]] = []
        k = 0  # the RK8 steps start at step k
        if self.extended_taylor:
            kern = self.taylor_kernel or extended_taylor
            n, nx, fail, max_abs = kern.run_steps(y0, pa, pb, qs, self._arc_first_steps, out_y, out_t, x[0], x[2],
                                                  x[3], True, stop_on_crossing)
            k = pa.size if fail < 0 else fail
            # the crossings of the samples kept (a failed step is the RK8 steps' to redo)
            stop_at = pa[fail] if fail >= 0 else pb[n - 2] if stop_on_crossing and n >= 2 else math.inf
            events = [(float(x[0][i]), dynamics.KIND_CROSSING, float(x[2][i]), float(x[3][i]))
                      for i in range(min(nx, max_events)) if x[0][i] <= stop_at]
            if fail < 0:
                return self._extended_result(pa, pb, qs, y0, out_y, out_t, n, False, max_abs, events)
        y_k = out_y[k].copy() if k > 0 else y0
        t_k = out_t[k]  # the Taylor steps' T at the sample where the RK8 steps start
        try:
            n, nx, slack, mx = dynamics.run(y_k, pa[k:], pb[k:], qs[k:], True, out_y[k:], out_t[k:],
                                            *[a[len(events):] for a in x], stop_on_crossing)
        except ValueError as exc:  # dynamics.SPIN_UP_MESSAGE: the substep bound
            raise IntegrationError(str(exc)) from None
        if k > 0:
            out_t[k] = t_k
        events += [(float(x[0][i]), int(x[1][i]), float(x[2][i]), float(x[3][i]))
                   for i in range(len(events), min(len(events) + nx, max_events))]
        ys = np.empty(dynamics.NSTATE)  # the RK8 steps missed a dip of T the Taylor steps hold in step k: its zero
        if self.extended_taylor and not (slack and n == 2) and (
                z := kern.slack_in_step(y_k, pb[k] - pa[k], qs[k], ys)) >= 0.0:
            out_y[k + 1], out_t[k + 1], n, slack, mx = ys, dynamics.tension_scaled(z, ys, qs[k]), 2, True, abs(ys[0])
            events = [e for e in events if e[0] <= pa[k] + z and e[1] == dynamics.KIND_CROSSING] + [
                (pa[k] + z, dynamics.KIND_SLACK, out_t[k + 1], ys[1])]
        max_abs = max(max_abs, mx)
        return self._extended_result(pa, pb, qs, y0, out_y, out_t, k + n, slack, max_abs, events)

    def _extended_result(self, pa: np.ndarray, pb: np.ndarray, qs: np.ndarray, y0: np.ndarray, out_y: np.ndarray,
                         out_t: np.ndarray, n: int, slack: bool, max_abs: float,
                         events: list[tuple[float, int, float, float]]) -> SimResult:
        psi = np.concatenate([[self.psi_start], pb[:n - 1]])
        y = out_y[:n]
        self._check_finite(y[:, 0], y[:, 1])  # first: a diverged run reads as "not taut" without a slack event
        if slack:
            psi[-1] = next(e[0] for e in events if e[1] == dynamics.KIND_SLACK)
            out_t[n - 1] = min(out_t[n - 1], 0.0)  # the located zero of T, never a rounding above it
        lr = np.empty(n)  # l' = la + lb l of the step ending at each sample (sample 0: the first step's)
        lr[0] = qs[0][0] + qs[0][1] * y0[4]
        np.multiply(qs[:n - 1, 1], y[1:, 4], out=lr[1:])
        lr[1:] += qs[:n - 1, 0]
        lr *= self.config.omega_rad_s
        res = self._result(psi, y, lr, out_t[:n] * self.config.tension_scale_n_per_m, float(max_abs))
        for e in events:
            self._add_event(res, e)
        return res

    def _run_beads(self, max_events: int) -> SimResult:
        """The flexible tether of :mod:`tether_sim.core.beads`; theta, phi and l are the chord's."""
        from tether_sim.core import beads

        model = beads.BeadModel.from_sim(self)
        br = beads.integrate(model, self, max_events)
        ch = br.chord
        y = np.column_stack([ch[:, 0], ch[:, 1], ch[:, 2], ch[:, 3], ch[:, 4]])
        self._check_finite(y[:, 0], y[:, 1])
        res = self._result(br.psi, y, ch[:, 5] * self.config.omega_rad_s, br.tension_n,
                           float(np.max(np.abs(ch[:, 0]))))
        res.crossings = [self._crossing(p, t, w) for p, t, w in br.crossings]
        res.tether_shape_m = beads.shape(br.states[-1], model.n)[0]
        res.max_bow_m = max(beads.shape(st, model.n)[1] for st in br.states)
        return res

    def _result(self, psi: np.ndarray, y: np.ndarray, lrate: np.ndarray, tension: np.ndarray,
                max_abs: float) -> SimResult:
        col = [np.ascontiguousarray(y[:, i]) for i in range(5)]  # a copy only of a column stored by rows
        return SimResult(psi, col[0], col[1], self.config.omega_rad_s, self.psi_start, max_abs_theta=max_abs,
                         phi=col[2], phi_prime=col[3], length_m=col[4], length_rate_m_s=lrate, tension_values=tension)

    def _add_event(self, res: SimResult, e: tuple[float, int, float, float], length_m: float = math.nan) -> None:
        psi, kind, val, w = e
        if kind == dynamics.KIND_CROSSING:
            res.crossings.append(self._crossing(psi, val, w))
        else:
            res.slack_events.append(self._slack(psi, w, res.theta[-1], float(res.length_m[-1])
                                                if res.length_m is not None else length_m))

    def _slack(self, psi: float, w: float, theta: float, length_m: float) -> SlackEvent:
        om = self.config.omega_rad_s
        return SlackEvent(float(psi), float((psi - self.psi_start) / TWO_PI), float((psi - self.psi_start) / om),
                          float(theta), float(w * om), float(length_m))

    def _run_stepper(self, controller: Callable[[State], float], max_events: int) -> SimResult:
        st = self.stepper()
        rows = [st._row()]
        crossings: list[Crossing] = []
        slacks: list[SlackEvent] = []
        while not st.done:
            cmd = float(controller(st.state))
            a, b = st.peek()
            for ev in st.advance(self.model.step_density(a, b), cmd):
                if isinstance(ev, Crossing):
                    if len(crossings) < max_events:
                        crossings.append(ev)
                else:
                    slacks.append(ev)
            rows.append(st._row())
        arr = np.array(rows)
        res = self._result(arr[:, 0], arr[:, 1:6], arr[:, 6], arr[:, 7], st.max_abs_theta)
        res.crossings, res.slack_events = crossings, slacks
        return res

    def _crossing(self, psi: float, theta: float, theta_prime: float) -> Crossing:
        om = self.config.omega_rad_s
        return Crossing(float(psi), float((psi - self.psi_start) / TWO_PI),
                        float((psi - self.psi_start) / om), float(theta), float(theta_prime * om))

    def stepper(self) -> Stepper:
        """A step-at-a-time view of this run with the same schedule (for the ROS simulator)."""
        return Stepper(self)


