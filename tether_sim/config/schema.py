"""The one parameter schema of tether_sim.

Every knob of a run is declared here once: its name (ROS parameter naming,
unit in the name where it has one), type, default, unit, allowed range and a
description.  The CLI builds its options from it, the YAML files in
``msg_configs/`` are checked against it and the ROS nodes declare their
parameters (with descriptors) from it, so the three can never disagree.

The schema holds no file IO: :mod:`tether_sim.config.scenario` reads the
parameter files, :class:`tether_sim.config.run_config.RunConfig` is the typed,
frozen run configuration built from validated values.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from tether_sim.errors import ParameterError, clip, short_repr

__all__ = [
    "Param",
    "PARAMS",
    "PARAM_BY_NAME",
    "DENSITY_MODELS",
    "ORBIT_MODELS",
    "SHADOW_MODELS",
    "LENGTH_LAWS",
    "CONTROLLERS",
    "DEFAULT_SCALE_HEIGHT_KM",
    "defaults",
    "validate",
    "json_safe",
]


@dataclass(frozen=True)
class Param:
    """One parameter: name, type, default, unit, range and description.

    ``minimum``/``maximum`` are inclusive unless ``exclusive_min`` /
    ``exclusive_max`` is set; ``choices`` restricts a string.
    """

    name: str
    type: type
    default: Any
    unit: str
    description: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_min: bool = False
    exclusive_max: bool = False
    choices: tuple[str, ...] = ()
    group: str = "physics"
    cli: bool = True

    def range_text(self) -> str:
        """The allowed values in words, e.g. ``> 0`` or ``[0, 2000]``."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        lo, hi = self.minimum, self.maximum
        if lo is not None and hi is not None:
            return f"{'(' if self.exclusive_min else '['}{lo:g}, {hi:g}{')' if self.exclusive_max else ']'}"
        if lo is not None:
            return f"{'>' if self.exclusive_min else '>='} {lo:g}"
        if hi is not None:
            return f"{'<' if self.exclusive_max else '<='} {hi:g}"
        return "any"

    def check(self, value: Any, *, strict: bool = False) -> Any:
        """Return ``value`` coerced to the parameter's type, or raise ParameterError.

        ``strict`` (parameter files): the value must already have the parameter's ROS 2 type, as rcl
        types it (a float parameter refuses the integer ``160``, an integer one the double ``1.0``).
        """
        unit = f" {self.unit}" if self.unit and self.unit != "1" else ""
        if self.type is bool:
            if not isinstance(value, bool):
                raise ParameterError(self.name, f"must be true or false, got {short_repr(value)}")
            return value
        if self.type is str:
            if not isinstance(value, str):
                raise ParameterError(self.name, f"must be a string, got {short_repr(value)}")
            if self.choices and value not in self.choices:
                raise ParameterError(self.name, f"must be {self.range_text()}, got {short_repr(value)}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(self.name, f"must be a number ({self.range_text()}{unit}), got {short_repr(value)}")
        if strict and self.type is float and not isinstance(value, float):
            raise ParameterError(self.name, f"must be a floating-point number, got the integer {short_repr(value)} "
                                 f"(ROS 2 types it as an integer: write {short_repr(value)}.0)")
        if strict and self.type is int and not isinstance(value, int):
            raise ParameterError(self.name, f"must be an integer, got {short_repr(value)} (ROS 2 types it as a "
                                 "double)")
        if isinstance(value, float) and not math.isfinite(value):
            raise ParameterError(self.name, f"must be finite ({self.range_text()}{unit}), got {value!r}")
        if self.type is int:
            if value != int(value):
                raise ParameterError(self.name, f"must be a whole number, got {short_repr(value)}")
            value = int(value)
        else:
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the double range
                raise ParameterError(self.name, f"must be {self.range_text()}{unit}, got {short_repr(value)}") \
                    from None
        lo, hi = self.minimum, self.maximum
        bad = (
            (lo is not None and (value <= lo if self.exclusive_min else value < lo))
            or (hi is not None and (value >= hi if self.exclusive_max else value > hi))
        )
        if bad:
            raise ParameterError(self.name, f"must be {self.range_text()}{unit}, got {short_repr(value, 40)}")
        return value


DENSITY_MODELS = ("two_level", "nrlmsis", "smooth", "nrlmsis_track")
ORBIT_MODELS = ("ecliptic", "inclined")
SHADOW_MODELS = ("cylindrical", "conical")
LENGTH_LAWS = ("rate", "exponential")
CONTROLLERS = ("none", "rupp", "robust", "mpc", "adaptive")
DRAG_ALTITUDES = ("main_body", "subsatellite")
TETHER_MODELS = ("rigid", "beads")
DEFAULT_SCALE_HEIGHT_KM = 22.0
"""Scale height (km) that carries the two-level densities to other altitudes (NRLMSIS's near 160 km): the
default of ``density_scale_height_km`` and of the altitude sweeps (:mod:`tether_sim.core.density`)."""

PARAMS: tuple[Param, ...] = (
    # --- orbit and tether (paper, Nomenclature and Eqs. 2-3) ---
    Param("earth_radius_km", float, 6378.0, "km", "Earth radius R_E (paper: 6378 km)", 1000.0, 100000.0),
    Param("altitude_km", float, 160.0, "km", "Circular-orbit altitude h; R = R_E + h (Eq. 3)", 0.0, 100000.0),
    Param("gravitational_parameter_m3_s2", float, 3.986004418e14, "m^3/s^2",
          "Earth gravitational parameter mu; omega = sqrt(mu / R^3)", 0.0, None, exclusive_min=True),
    Param("drag_coefficient", float, 2.2, "1", "Aerodynamic drag coefficient C_D", 0.0, None, exclusive_min=True),
    Param("area_m2", float, 1.0, "m^2", "Subsatellite area A normal to its velocity", 0.0, None, exclusive_min=True),
    Param("mass_kg", float, 20.0, "kg", "Subsatellite mass m", 0.0, None, exclusive_min=True),
    Param("tether_length_m", float, 1000.0, "m", "Tether length l", 0.0, None, exclusive_min=True),
    # --- atmosphere ---
    Param("density_model", str, "two_level", "", "Density model: two_level (paper), nrlmsis (NRLMSIS 2.1 at the "
          "subsolar and antisolar points), smooth (two levels blended over transition_width_deg), nrlmsis_track "
          "(NRLMSIS 2.1 along the actual track: latitude, longitude, local time)", choices=DENSITY_MODELS,
          group="atmosphere"),
    Param("corotating_atmosphere", bool, False, "", "Drag from the wind relative to an atmosphere co-rotating "
          "with the Earth (false: the paper's, opposite the orbital velocity)", group="atmosphere"),
    Param("earth_rotation_rad_s", float, 7.2921159e-5, "rad/s", "Earth rotation rate omega_E (co-rotating "
          "atmosphere, track longitudes)", 0.0, 1e-3, group="atmosphere"),
    # at most 10 kg/m^3 (8x sea level): anything denser is no atmosphere, and 1e308 would overflow the sweeps
    Param("rho_day_kg_m3", float, 1.1177e-9, "kg/m^3", "Day density rho_1 (two_level and smooth models)",
          0.0, 10.0, group="atmosphere"),
    Param("rho_night_kg_m3", float, 1.04e-9, "kg/m^3", "Night (Earth-shadow) density rho_2 (two_level and smooth)",
          0.0, 10.0, group="atmosphere"),
    Param("transition_width_deg", float, 5.0, "deg", "Angular width of the smooth day/night transition",
          0.0, 90.0, exclusive_min=True, group="atmosphere"),
    Param("f107_sfu", float, 150.0, "sfu", "NRLMSIS daily F10.7 solar flux (always explicit: nothing is downloaded)",
          0.0, 1000.0, exclusive_min=True, group="atmosphere"),
    Param("f107a_sfu", float, 150.0, "sfu", "NRLMSIS 81-day mean F10.7", 0.0, 1000.0, exclusive_min=True,
          group="atmosphere"),
    Param("ap", float, 4.0, "1", "NRLMSIS daily geomagnetic Ap index", 0.0, 400.0, group="atmosphere"),
    Param("msis_epoch", str, "2000-03-20T12:00:00", "UTC", "NRLMSIS date and time (ISO 8601, UTC); fixes the "
          "subsolar point and season; also the epoch of the run's start for the orbit and the Sun",
          group="atmosphere"),
    # --- orbit and shadow (beyond the paper; the defaults are the paper's) ---
    Param("orbit_model", str, "ecliptic", "", "Orbit: ecliptic (paper: the Sun fixed in the orbit plane), "
          "inclined (inclination_deg, raan_deg at msis_epoch, Sun from an offline ephemeris)",
          choices=ORBIT_MODELS, group="orbit"),
    Param("inclination_deg", float, 51.6, "deg", "Inclination of the inclined orbit to the equator", 0.0, 180.0,
          group="orbit"),
    Param("raan_deg", float, 0.0, "deg", "Right ascension of the ascending node of the inclined orbit", 0.0,
          360.0, group="orbit"),
    Param("shadow_model", str, "cylindrical", "", "Earth shadow: cylindrical (paper) or conical (umbra and "
          "penumbra, density weighted by the lit fraction of the solar disk)", choices=SHADOW_MODELS,
          group="orbit"),
    # --- tether length law (beyond the paper; the defaults keep the paper's constant length) ---
    Param("length_law", str, "rate", "", "Tether length law: rate (dl/dt = length_rate_m_s until a length limit), "
          "exponential (dl/dt = length_rate_m_s * l / tether_length_m until a limit); a controller's command "
          "overrides either", choices=LENGTH_LAWS, group="tether"),
    Param("length_rate_m_s", float, 0.0, "m/s", "Reel rate dl/dt at the start (> 0 deploys, < 0 retrieves; "
          "0 = the paper's constant length)", -100.0, 100.0, group="tether"),
    Param("length_min_m", float, 1.0, "m", "Shortest tether: retrieval stops here", 0.0, None,
          exclusive_min=True, group="tether"),
    Param("length_max_m", float, 100000.0, "m", "Longest tether: deployment stops here", 0.0, None,
          exclusive_min=True, group="tether"),
    # --- real tether (beyond the paper; the defaults keep the rigid massless tether; core/tether.py) ---
    Param("drag_altitude", str, "main_body", "", "Where the density acts: main_body (paper: every drag at the "
          "orbit altitude) or subsatellite (the subsatellite, each tether element and each bead at its own "
          "altitude, through the density model's local scale height)", choices=DRAG_ALTITUDES, group="tether"),
    Param("density_scale_height_km", float, DEFAULT_SCALE_HEIGHT_KM, "km", "Scale height carrying the two_level "
          "and smooth densities below the orbit (drag_altitude subsatellite; the NRLMSIS models use their own)",
          1.0, 1000.0, group="tether"),
    Param("tether_linear_density_kg_m", float, 0.0, "kg/m", "Tether mass per length lambda (0: massless, the "
          "paper); the tether may weigh at most 10 times the subsatellite", 0.0, 10.0, group="tether"),
    Param("tether_diameter_m", float, 0.0, "m", "Tether diameter d for its distributed drag (0: no tether drag, "
          "the paper)", 0.0, 0.1, group="tether"),
    Param("tether_drag_coefficient", float, 2.2, "1", "Tether drag coefficient C_Dt on d x length (free-molecular "
          "cylinder, diffuse re-emission: about 2.2)", 0.0, 10.0, exclusive_min=True, group="tether"),
    Param("tether_model", str, "rigid", "", "Tether: rigid (straight, inextensible: the dumbbell) or beads "
          "(lumped masses joined by tension-only elastic segments)", choices=TETHER_MODELS, group="tether"),
    Param("tether_segments", int, 20, "1", "Segments N of the beads tether (N - 1 inner beads)", 1, 200,
          group="tether"),
    Param("tether_axial_stiffness_n", float, 4.0e4, "N", "Axial stiffness EA of the beads tether (default: 1 mm "
          "Dyneema braid class)", 0.0, 1e10, exclusive_min=True, group="tether"),
    Param("tether_damping_ratio", float, 0.0, "1", "Damping ratio of each beads segment's axial mode (Kelvin-Voigt "
          "dashpot; acts only while the segment is taut)", 0.0, 10.0, group="tether"),
    # --- initial condition (paper Fig. 4: Psi = -Psi1, theta = theta_01, theta' = 0) ---
    Param("initial_psi_deg", float, float("nan"), "deg", "Initial true anomaly Psi; NaN = -Psi1 (start of day, "
          "as in the paper)", -360.0, 360.0, group="initial"),
    Param("initial_theta_deg", float, float("nan"), "deg", "Initial libration angle theta; NaN = theta_0 of the "
          "initial arc (the paper's theta_01)", -180.0, 180.0, group="initial"),
    Param("initial_theta_rate_rad_s", float, 0.0, "rad/s", "Initial libration rate dtheta/dt", -1.0, 1.0,
          group="initial"),
    Param("initial_phi_deg", float, 0.0, "deg", "Initial out-of-plane angle phi (0 = the paper's in-plane motion)",
          -89.0, 89.0, group="initial"),
    Param("initial_phi_rate_rad_s", float, 0.0, "rad/s", "Initial out-of-plane rate dphi/dt", -1.0, 1.0,
          group="initial"),
    # --- integration ---
    Param("orbits", float, 12.0, "orbit", "Length of the run in orbits", 0.0, 100000.0, exclusive_min=True,
          group="integration"),
    Param("step_deg", float, 2.0, "deg", "Integration step in true anomaly Psi (steps also end at every day/night "
          "switch, so a step may be shorter)", 0.0, 30.0, exclusive_min=True, group="integration"),
    # --- libration control by reel rate (tether_sim.control; CLI --controller, the controller node) ---
    Param("controller", str, "none", "", "Reel-rate control law: none (the scenario's own length law), rupp "
          "(classical Rupp-type length/libration-rate law), robust (H-infinity worst-case design with day/night "
          "preview), mpc (receding-horizon min-max reel schedule over the density band, control/mpc.py), "
          "adaptive (robust with its band re-centred on the measured drag, control/adaptive.py)",
          choices=CONTROLLERS, group="control"),
    Param("controller_max_reel_rate_m_s", float, 0.2, "m/s", "Largest reel rate |dl/dt| the controller commands",
          0.0, 100.0, exclusive_min=True, group="control"),
    Param("controller_min_length_m", float, 100.0, "m", "Shortest tether the controller reels in to",
          0.0, None, exclusive_min=True, group="control"),
    Param("controller_max_length_m", float, 3000.0, "m", "Longest tether the controller deploys to",
          0.0, None, exclusive_min=True, group="control"),
    Param("controller_max_drag_parameter", float, 2.95, "1", "C_i guard: the controller never shortens the tether "
          "below the length where C_i (Eq. 2) at controller_rho_max_kg_m3 reaches this (< 3: a steady state "
          "exists)", 0.0, 3.0, exclusive_min=True, exclusive_max=True, group="control"),
    Param("controller_rho_min_kg_m3", float, 0.8e-9, "kg/m^3", "Lowest density the robust design must handle "
          "(uncertainty band; default: 160 km)", 0.0, None, exclusive_min=True, group="control"),
    Param("controller_rho_max_kg_m3", float, 1.25e-9, "kg/m^3", "Highest density the robust design must handle "
          "(uncertainty band; also the C_i guard's density)", 0.0, None, exclusive_min=True, group="control"),
    Param("controller_theta_ref_deg", float, float("nan"), "deg", "Angle the robust law holds; NaN = the largest "
          "whose length at controller_rho_min_kg_m3 passes the C_i guard at controller_rho_max_kg_m3",
          0.0, 90.0, group="control"),
    Param("controller_length_ref_m", float, float("nan"), "m", "Length the rupp law regulates to; NaN = "
          "tether_length_m", 0.0, None, exclusive_min=True, group="control"),
    Param("controller_preview", bool, True, "", "Robust law: use the day/night switch times (orbit geometry) and "
          "the remembered arc densities as preview feedforward", group="control"),
    Param("controller_periodic", bool, True, "", "Robust law (with preview): track the periodic reel schedule "
          "of least libration for the estimated day/night densities (control/periodic.py, P1)", group="control"),
    Param("sensing", str, "perfect", "", "What the law sees: perfect (the true state) or realistic (the sensor "
          "model of control/sensor.py through the Kalman filter of control/estimator.py)",
          choices=("perfect", "realistic"), group="control"),
    Param("seed", int, 0, "1", "Seed of the sensor noise (numpy Generator): a run is reproducible for a seed",
          0, 2**31 - 1, group="control"),
    Param("sensor_rate_hz", float, 1.0, "Hz", "Sensor: tether-angle and encoder sample rate", 0.0, 1000.0,
          exclusive_min=True, group="control"),
    Param("sensor_latency_s", float, 0.5, "s", "Sensor: delay from a sample to its use by the estimator",
          0.0, 60.0, group="control"),
    Param("sensor_angle_sigma_deg", float, 0.1, "deg", "Sensor: white noise (1 sigma) of theta and phi",
          0.0, 10.0, group="control"),
    Param("sensor_angle_bias_deg", float, 0.05, "deg", "Sensor: constant bias of theta and phi", -10.0, 10.0,
          group="control"),
    Param("sensor_angle_quantum_deg", float, 0.01, "deg", "Sensor: angle quantisation step (0: none)", 0.0, 1.0,
          group="control"),
    Param("sensor_length_sigma_m", float, 0.001, "m", "Sensor: reel-encoder length white noise (1 sigma)", 0.0, 100.0,
          group="control"),
    Param("sensor_length_quantum_m", float, 0.001, "m", "Sensor: reel-encoder length quantisation step (0: none)",
          0.0, 10.0, group="control"),
    Param("design_drag_coefficient", float, float("nan"), "1", "Controller's design model C_D; NaN = the plant's "
          "drag_coefficient", 0.0, None, exclusive_min=True, group="control"),
    Param("design_mass_kg", float, float("nan"), "kg", "Controller's design model subsatellite mass; NaN = the "
          "plant's mass_kg", 0.0, None, exclusive_min=True, group="control"),
    Param("design_area_m2", float, float("nan"), "m^2", "Controller's design model area; NaN = the plant's area_m2",
          0.0, None, exclusive_min=True, group="control"),
    # --- reel actuator of the plant (core/reel.py; applies to every commanded reel rate) ---
    Param("reel_lag_s", float, 0.0, "s", "Reel: first-order lag time constant tau of the commanded rate (0: the "
          "reel follows the command)", 0.0, 3600.0, group="tether"),
    Param("reel_max_rate_m_s", float, 0.0, "m/s", "Reel: motor rate limit |dl/dt| (0: none)", 0.0, 100.0,
          group="tether"),
    Param("reel_max_accel_m_s2", float, 0.0, "m/s^2", "Reel: acceleration limit |d2l/dt2| (0: none)", 0.0, 100.0,
          group="tether"),
    # --- ROS runtime (simulator node) ---
    Param("realtime_factor", float, 1000.0, "1", "Simulated seconds per wall-clock second (default: one orbit in "
          "about 5 s, so a person can watch and a depth-10 subscriber keeps up); 0 = as fast as possible; "
          "values in (0, 0.001) are refused", 0.0, 1e9, group="runtime", cli=False),
    Param("density_source", str, "auto", "", "Simulator: where the density of each step comes from: auto (an "
          "external source on the graph, else the internal model), internal (the core model, no requests), "
          "external (lockstep requests only)", choices=("auto", "internal", "external"), group="runtime",
          cli=False),
    Param("reel_rate_source", str, "schema", "", "Simulator: the reel rate of each step: schema (the scenario's "
          "own length law) or command (lockstep with /tether/reel_rate_cmd)", choices=("schema", "command"),
          group="runtime", cli=False),
    Param("start_wait_s", float, 3.5, "s", "Simulator: discovery settle time before the first step, longer than "
          "Fast DDS's 3 s participant announcement period, so subscribers started before the run get every "
          "sample (0: start at once)", 0.0, 60.0, group="runtime", cli=False),
    Param("wait_for_subscribers", int, 0, "1", "Simulator: before the first step also wait until this many "
          "subscriptions are matched on /tether/joint_states and /tether/theta together", 0, 1000,
          group="runtime", cli=False),
    Param("start_timeout_s", float, 10.0, "s", "Simulator: the longest start-up wait (then it warns and starts)",
          0.0, 3600.0, group="runtime", cli=False),
    Param("publish_every", int, 1, "step", "Publish the state every N integration steps", 1, 1000000,
          group="runtime", cli=False),
    Param("density_timeout_s", float, 2.0, "s", "Wall-clock wait for a density before the simulator warns "
          "that its source is gone", 0.0, 3600.0, exclusive_min=True, group="runtime", cli=False),
    Param("command_timeout_s", float, 10.0, "s", "Wall-clock wait for the reel-rate command (reel_rate_source: "
          "command) before the simulator holds the safe rate 0 m/s", 0.0, 3600.0, exclusive_min=True,
          group="runtime", cli=False),
    Param("autostart", bool, True, "", "Start stepping as soon as the node is up (false: wait for resume)",
          group="runtime", cli=False),
    Param("warn_angle_deg", float, 75.0, "deg", "Monitor: |theta| above which /diagnostics turns WARN",
          0.0, 90.0, group="runtime", cli=False),
    Param("out_of_plane_warn_deg", float, 30.0, "deg", "Monitor: |phi| above which the out-of-plane angle is "
          "flagged (event and /diagnostics WARN)", 0.0, 90.0, group="runtime", cli=False),
    Param("scene_period_s", float, 240.0, "s", "Scene: simulated time between two /tether/scene MarkerArrays "
          "(0 = one per sample)", 0.0, 1e9, group="runtime", cli=False),
)

PARAM_BY_NAME: dict[str, Param] = {p.name: p for p in PARAMS}


def defaults(names: Iterable[str] | None = None) -> dict[str, Any]:
    """Default values of the named parameters (all when ``names`` is None)."""
    names = PARAM_BY_NAME if names is None else names
    return {n: PARAM_BY_NAME[n].default for n in names}


def validate(values: Mapping[str, Any], *, partial: bool = False, strict: bool = False) -> dict[str, Any]:
    """Check and coerce ``values`` against the schema.

    Unknown keys are an error.  With ``partial`` the result holds only the
    given keys; otherwise missing keys take their defaults.  ``strict``: every
    value must already have its parameter's ROS 2 type (see :meth:`Param.check`).
    Cross-field rules that need the physics (e.g. C_i < 3) live in
    :func:`tether_sim.core.physics.TetherConfig.check`.
    """
    out: dict[str, Any] = {} if partial else defaults()
    for key, value in values.items():
        if key not in PARAM_BY_NAME:
            raise ParameterError(clip(str(key), 80), "unknown parameter (known: " + ", ".join(PARAM_BY_NAME) + ")")
        p = PARAM_BY_NAME[key]
        if p.type is float and isinstance(value, float) and math.isnan(value) and math.isnan(p.default):
            out[key] = value  # NaN means "derive it", allowed where the default is NaN
            continue
        out[key] = p.check(value, strict=strict)
    return out


def json_safe(x: Any) -> Any:
    """``x`` with every NaN/inf float (in dicts, lists, tuples) as None, so ``json.dumps`` gives strict JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, Mapping):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    return x
