"""Geometry of the 3D scene (no ROS): where the main body, tether, subsatellite, Earth and Sun are.

The scene is drawn in ``orbit_frame`` (:data:`FRAME`): a non-rotating frame centred on the main
body, with inertial axes

* ``x``: toward the Sun.  Psi = 0 is the instant the local vertical is parallel to the sunbeam
  (the paper's origin of the true anomaly), so the zenith there is ``+x``;
* ``z``: the orbit normal; the orbital motion is counter-clockwise about ``+z``;
* ``y = z x x``: the along-track direction at Psi = 0.

At true anomaly Psi the zenith (local vertical, away from the Earth) is
``u_r = (cos Psi, sin Psi, 0)``, the along-track direction (local horizontal in the orbit plane,
along the velocity) ``u_v = (-sin Psi, cos Psi, 0)`` and the orbit normal ``u_n = (0, 0, 1)``.

The tether points from the main body to the subsatellite.  ``theta`` (the paper's in-plane angle,
Eq. 1) is measured from the nadir ``-u_r``, positive trailing (drag pushes the subsatellite back,
Eq. 4: ``sin theta_0 = C / 3 > 0``); ``phi`` is the out-of-plane angle, positive toward ``+u_n``::

    r_sub = l (-cos(phi) sin(theta) u_v - cos(phi) cos(theta) u_r + sin(phi) u_n)

This is the chain of the URDF (``urdf/tether_sim.urdf``): in ``lvlh`` (x = ``u_v``, z = nadir,
y = -``u_n``, the frame of ``/tether/drag``) the joint ``in_plane_libration`` turns by theta about
the orbit normal (axis ``0 -1 0``), ``out_of_plane_libration`` by phi about the new x axis and the
prismatic ``tether_length`` moves the subsatellite a distance l along the new z axis.

This is also the convention of the extended model (:mod:`tether_sim.core.integrators.extended`:
r = l (-cos phi cos theta,
-cos phi sin theta, sin phi) in (radial, along-track, normal)).

Day and night follow the paper's cylindrical shadow (day on ``-Psi1 <= Psi < Psi1``), with the
smooth model's blend where it applies (:func:`tether_sim.core.integrators.taylor.day_weight`).  The Earth is 160 km
below a 1 km tether, so it is not drawn around the main body; an *orbit inset* beside it shows the
orbit to scale instead: the Earth (radius R_E), the orbit (radius R) and the Earth's shadow scaled by
``k = INSET_RADIUS_TETHERS l / R``, centred :data:`INSET_OFFSET_TETHERS` tether lengths from the
main body along ``-y``, with a dot at the main body's place on it (inside the drawn shadow exactly on
the paper's night arc).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tether_sim.core.physics import TWO_PI
from tether_sim.errors import ParameterError

__all__ = ["FRAME", "INSET_RADIUS_TETHERS", "INSET_OFFSET_TETHERS", "SceneScenario", "SceneState", "scene_state",
           "orbit_axes", "subsatellite_position", "parse_scenario", "to_orbit_frame", "TetherShape", "tether_shape"]

FRAME = "orbit_frame"
"""frame_id of every marker of the scene."""

INSET_RADIUS_TETHERS = 2.0
"""Radius of the orbit in the orbit inset, in tether lengths."""
INSET_OFFSET_TETHERS = 4.5
"""Distance of the orbit inset's centre (the Earth's) from the main body along -y, in tether lengths."""

Vec = tuple[float, float, float]


@dataclass(frozen=True)
class SceneScenario:
    """What the scene needs from a run (from ``/tether/scenario``, see :func:`parse_scenario`)."""

    psi_start_rad: float
    omega_rad_s: float
    psi1_rad: float
    orbit_radius_m: float
    earth_radius_m: float
    tether_length_m: float
    theta0_day_rad: float
    theta0_night_rad: float
    blend_width_rad: float = 0.0
    run: int = 0
    end_s: float = math.inf
    """Sim time of the run's last sample ((Psi_end - Psi_start) / omega), inf when the scenario does not say."""
    orbit: Any = None
    """:class:`tether_sim.core.orbit.OrbitGeometry` when the run is not the paper's (inclined orbit, conical
    shadow): then the Sun direction and the lit fraction come from it; None: the paper's fixed Sun and
    cylindrical shadow."""

    def psi_at(self, t_s: float) -> float:
        """True anomaly Psi (rad, unwrapped) at sim time ``t_s``: Psi = Psi_start + omega t."""
        return self.psi_start_rad + self.omega_rad_s * t_s

    def orbit_at(self, t_s: float) -> float:
        """Orbits since the start (float) at sim time ``t_s``."""
        return self.omega_rad_s * t_s / TWO_PI


def parse_scenario(text: str) -> SceneScenario:
    """A :class:`SceneScenario` from the JSON of ``/tether/scenario``; ParameterError naming a bad field."""
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise ParameterError("scenario", f"not JSON: {exc}") from None
    if not isinstance(doc, Mapping):
        raise ParameterError("scenario", "not a JSON object")
    params = doc.get("parameters") or {}
    derived = doc.get("derived") or {}

    def num(src: Mapping[str, Any], key: str, where: str) -> float:
        v = src.get(key) if isinstance(src, Mapping) else None
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"scenario.{where}{key}", f"missing or not a finite number: {v!r}")
        return float(v)

    def angle(key: str) -> float:
        """theta_0 of an arc (Eq. 4), rad; NaN where there is none (C_i >= 3: null in the JSON)."""
        return math.nan if isinstance(derived, Mapping) and derived.get(key) is None else \
            math.radians(num(derived, key, "derived."))

    width = 0.0
    if isinstance(params, Mapping) and params.get("density_model") == "smooth":
        width = math.radians(num(params, "transition_width_deg", "parameters."))
    length = num(params, "tether_length_m", "parameters.")
    if length <= 0.0:
        raise ParameterError("scenario.parameters.tether_length_m", f"must be > 0, got {length:g}")
    run = doc.get("run", 0)
    end_s = math.inf
    if isinstance(doc.get("psi_end_rad"), (int, float)) and not isinstance(doc.get("psi_end_rad"), bool):
        end_s = (float(doc["psi_end_rad"]) - num(doc, "psi_start_rad", "")) / num(derived, "omega_rad_s", "derived.")
    orbit = None
    if isinstance(params, Mapping) and (params.get("orbit_model", "ecliptic") != "ecliptic"
                                        or params.get("shadow_model", "cylindrical") != "cylindrical"):
        from tether_sim.core.orbit import OrbitGeometry

        try:
            orbit = OrbitGeometry(params, num(derived, "omega_rad_s", "derived."))
        except (KeyError, TypeError, ValueError) as exc:
            raise ParameterError("scenario.parameters", f"orbit geometry: {exc}") from None
        orbit.psi_ref = num(doc, "psi_start_rad", "")
    return SceneScenario(
        psi_start_rad=num(doc, "psi_start_rad", ""),
        omega_rad_s=num(derived, "omega_rad_s", "derived."),
        psi1_rad=math.radians(num(derived, "psi1_deg", "derived.")),
        orbit_radius_m=num(derived, "orbit_radius_m", "derived."),
        earth_radius_m=num(params, "earth_radius_km", "parameters.") * 1000.0,
        tether_length_m=length,
        theta0_day_rad=angle("theta0_day_deg"),
        theta0_night_rad=angle("theta0_night_deg"),
        blend_width_rad=width,
        run=int(run) if isinstance(run, int) and not isinstance(run, bool) else 0,
        end_s=end_s,
        orbit=orbit,
    )


def orbit_axes(psi_rad: float) -> tuple[Vec, Vec, Vec]:
    """(zenith ``u_r``, along-track ``u_v``, orbit normal ``u_n``) at true anomaly ``psi_rad``, in orbit_frame."""
    c, s = math.cos(psi_rad), math.sin(psi_rad)
    return (c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0)


def subsatellite_position(psi_rad: float, theta_rad: float, phi_rad: float, length_m: float) -> Vec:
    """Subsatellite relative to the main body in orbit_frame, m (module docstring)."""
    u_r, u_v, _ = orbit_axes(psi_rad)
    a = -length_m * math.cos(phi_rad) * math.sin(theta_rad)  # along u_v (trailing for theta > 0)
    b = -length_m * math.cos(phi_rad) * math.cos(theta_rad)  # along u_r (nadir for theta = 0)
    n = length_m * math.sin(phi_rad)  # along u_n
    return (a * u_v[0] + b * u_r[0], a * u_v[1] + b * u_r[1], n)


def to_orbit_frame(psi_rad: float, points_m: Any) -> list[Vec]:
    """Points given in (radial, along-track, normal) of the main body's orbit (the bead model's axes,
    :mod:`tether_sim.core.beads`) in orbit_frame at true anomaly ``psi_rad``, m."""
    u_r, u_v, _ = orbit_axes(psi_rad)
    return [(float(x * u_r[0] + y * u_v[0]), float(x * u_r[1] + y * u_v[1]), float(z)) for x, y, z in points_m]


@dataclass(frozen=True)
class TetherShape:
    """A bead tether as drawn: its points (main body first, subsatellite last) and its largest bow."""

    points_m: tuple[Vec, ...]
    bow_m: float
    """Largest distance of a bead from the chord main body -> subsatellite, m."""
    bow_index: int
    """The bead of the largest bow (0: the main body, i.e. no bow)."""


def tether_shape(points_m: Any) -> TetherShape:
    """The :class:`TetherShape` of bead positions in orbit_frame (at least the main body and the subsatellite);
    ParameterError when fewer than two points or one is not finite."""
    pts = tuple((float(p[0]), float(p[1]), float(p[2])) for p in points_m)
    if len(pts) < 2 or not all(math.isfinite(c) for p in pts for c in p):
        raise ParameterError("beads", f"need at least 2 finite positions, got {len(pts)}")
    ex, ey, ez = (pts[-1][i] - pts[0][i] for i in range(3))
    chord = math.sqrt(ex * ex + ey * ey + ez * ez) or 1.0
    ux, uy, uz = ex / chord, ey / chord, ez / chord
    best, where = 0.0, 0
    for i, (x, y, z) in enumerate(pts):
        dx, dy, dz = x - pts[0][0], y - pts[0][1], z - pts[0][2]
        along = dx * ux + dy * uy + dz * uz
        off = math.sqrt((dx - along * ux) ** 2 + (dy - along * uy) ** 2 + (dz - along * uz) ** 2)
        if off > best:
            best, where = off, i
    return TetherShape(pts, best, where)


def _day_weight(psi: float, psi1: float, width: float) -> float:
    # the one shadow rule of the core (numba; imported on first use)
    from tether_sim.core.integrators.taylor import day_weight

    return float(day_weight(psi, psi1, width))


def _orbit_sun(orbit: Any, psi: float) -> tuple[float, Vec]:
    """(lit fraction, Sun direction in orbit_frame) from the extended model's orbit geometry.

    orbit_frame's axes in ECI: x = the main body's direction at Psi = 0 (orbit noon at the epoch), y = the
    along-track direction there, z = the orbit normal."""
    u0 = orbit.u_noon
    x = math.cos(u0) * orbit.P + math.sin(u0) * orbit.Q
    y = -math.sin(u0) * orbit.P + math.cos(u0) * orbit.Q
    s = orbit.sun(psi)
    lit = float(orbit.lit_fraction(psi))
    return lit, (float(s @ x), float(s @ y), float(s @ orbit.H))


@dataclass(frozen=True)
class SceneState:
    """Everything a drawing of one sample needs, in orbit_frame (metres, radians)."""

    t_s: float
    psi_rad: float
    orbit: float
    theta_rad: float
    phi_rad: float
    length_m: float
    zenith: Vec
    along_track: Vec
    normal: Vec
    subsatellite_m: Vec
    sun: Vec
    day_weight: float
    equilibrium_rad: float
    inset_center_m: Vec
    """Centre of the orbit inset (the Earth's centre there)."""
    inset_scale: float
    """Scale k of the inset (drawn metres per true metre)."""
    inset_orbit_radius_m: float
    inset_earth_radius_m: float
    inset_main_body_m: Vec
    """The main body's place on the inset orbit."""

    @property
    def is_day(self) -> bool:
        """Day (sunlit) when the day weight (lit fraction) is at least 1/2 (exactly the paper's arcs for two_level)."""
        return self.day_weight >= 0.5


def scene_state(scenario: SceneScenario, t_s: float, theta_rad: float, phi_rad: float = 0.0,
                length_m: float | None = None) -> SceneState:
    """The scene of the sample at sim time ``t_s`` with angles ``theta_rad``, ``phi_rad`` and tether ``length_m``
    (default: the scenario's length)."""
    length = scenario.tether_length_m if length_m is None else float(length_m)
    if not (math.isfinite(theta_rad) and math.isfinite(phi_rad) and math.isfinite(length) and math.isfinite(t_s)):
        raise ParameterError("joint_states", "theta, phi, length and stamp must be finite")
    psi = scenario.psi_at(t_s)
    u_r, u_v, u_n = orbit_axes(psi)
    if scenario.orbit is None:  # the paper: the Sun fixed along +x, cylindrical shadow
        w = _day_weight(psi, scenario.psi1_rad, scenario.blend_width_rad)
        sun: Vec = (1.0, 0.0, 0.0)
    else:
        w, sun = _orbit_sun(scenario.orbit, psi)
    eq = scenario.theta0_day_rad if w >= 0.5 else scenario.theta0_night_rad
    # the orbit inset, to scale: Earth, orbit, shadow and the main body's place
    k = INSET_RADIUS_TETHERS * max(scenario.tether_length_m, 1.0) / scenario.orbit_radius_m
    c = (0.0, -INSET_OFFSET_TETHERS * max(scenario.tether_length_m, 1.0), 0.0)
    r_orbit = k * scenario.orbit_radius_m
    return SceneState(
        t_s=t_s, psi_rad=psi, orbit=scenario.orbit_at(t_s), theta_rad=theta_rad, phi_rad=phi_rad, length_m=length,
        zenith=u_r, along_track=u_v, normal=u_n,
        subsatellite_m=subsatellite_position(psi, theta_rad, phi_rad, length),
        sun=sun, day_weight=w, equilibrium_rad=eq,
        inset_center_m=c, inset_scale=k, inset_orbit_radius_m=r_orbit,
        inset_earth_radius_m=k * scenario.earth_radius_m,
        inset_main_body_m=(c[0] + r_orbit * u_r[0], c[1] + r_orbit * u_r[1], 0.0),
    )
