"""The typed, frozen configuration of one run, built once from the schema.

:class:`RunConfig` holds every parameter of :mod:`tether_sim.config.schema`
as a typed attribute (``cfg.altitude_km``); it is built by
:meth:`RunConfig.from_mapping`, which validates once, so the layers below
(``tether_sim.core`` and up) take a ``RunConfig`` and never re-check a dict.
Names, units, ranges and defaults live in the schema only: this class has no
defaults of its own.  It is also a read-only mapping (``cfg["altitude_km"]``,
``dict(cfg)``) for reports and JSON.

>>> cfg = RunConfig.from_mapping({"altitude_km": 170.0})
>>> cfg.altitude_km, cfg.tether_length_m
(170.0, 1000.0)
>>> cfg.replace(orbits=2.0).orbits
2.0
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from types import MappingProxyType
from typing import Any

from tether_sim.config.schema import PARAMS, validate

__all__ = ["RunConfig"]


@dataclasses.dataclass(frozen=True)
class RunConfig(Mapping[str, Any]):
    """Every schema parameter of one run, validated (see :mod:`tether_sim.config.schema` for units and ranges)."""

    # --- physics ---
    earth_radius_km: float
    altitude_km: float
    gravitational_parameter_m3_s2: float
    drag_coefficient: float
    area_m2: float
    mass_kg: float
    tether_length_m: float
    # --- atmosphere ---
    density_model: str
    corotating_atmosphere: bool
    earth_rotation_rad_s: float
    rho_day_kg_m3: float
    rho_night_kg_m3: float
    transition_width_deg: float
    f107_sfu: float
    f107a_sfu: float
    ap: float
    msis_epoch: str
    # --- orbit ---
    orbit_model: str
    inclination_deg: float
    raan_deg: float
    shadow_model: str
    # --- tether ---
    length_law: str
    length_rate_m_s: float
    length_min_m: float
    length_max_m: float
    drag_altitude: str
    density_scale_height_km: float
    tether_linear_density_kg_m: float
    tether_diameter_m: float
    tether_drag_coefficient: float
    tether_model: str
    tether_segments: int
    tether_axial_stiffness_n: float
    tether_damping_ratio: float
    # --- initial ---
    initial_psi_deg: float
    initial_theta_deg: float
    initial_theta_rate_rad_s: float
    initial_phi_deg: float
    initial_phi_rate_rad_s: float
    # --- integration ---
    orbits: float
    step_deg: float
    # --- control ---
    controller: str
    controller_max_reel_rate_m_s: float
    controller_min_length_m: float
    controller_max_length_m: float
    controller_max_drag_parameter: float
    controller_rho_min_kg_m3: float
    controller_rho_max_kg_m3: float
    controller_theta_ref_deg: float
    controller_length_ref_m: float
    controller_preview: bool
    controller_periodic: bool
    sensing: str
    seed: int
    sensor_rate_hz: float
    sensor_latency_s: float
    sensor_angle_sigma_deg: float
    sensor_angle_bias_deg: float
    sensor_angle_quantum_deg: float
    sensor_length_sigma_m: float
    sensor_length_quantum_m: float
    design_drag_coefficient: float
    design_mass_kg: float
    design_area_m2: float
    # --- tether ---
    reel_lag_s: float
    reel_max_rate_m_s: float
    reel_max_accel_m_s2: float
    # --- runtime ---
    realtime_factor: float
    density_source: str
    reel_rate_source: str
    start_wait_s: float
    wait_for_subscribers: int
    start_timeout_s: float
    publish_every: int
    density_timeout_s: float
    command_timeout_s: float
    autostart: bool
    warn_angle_deg: float
    out_of_plane_warn_deg: float
    scene_period_s: float
    extra: Mapping[str, Any] = dataclasses.field(default_factory=dict, compare=False, repr=False)
    """Validated schema parameters without a typed attribute here (empty when every Param has one)."""

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> RunConfig:
        """Validate ``values`` against the schema (missing keys take the schema's defaults) and freeze them."""
        if isinstance(values, RunConfig):
            return values
        return cls._of_valid(validate(values))

    @classmethod
    def _of_valid(cls, p: Mapping[str, Any]) -> RunConfig:
        typed = {f.name for f in dataclasses.fields(cls)} - {"extra"}
        return cls(**{k: v for k, v in p.items() if k in typed},
                   extra=MappingProxyType({k: v for k, v in p.items() if k not in typed}))

    def replace(self, **changes: Any) -> RunConfig:
        """A copy with ``changes`` (schema names), validated."""
        return RunConfig._of_valid(validate({**self, **changes}))

    def as_dict(self) -> dict[str, Any]:
        """Every parameter by name, in the schema's order."""
        return dict(self)

    def __getitem__(self, key: str) -> Any:
        if key != "extra" and key in _FIELDS:
            return getattr(self, key)
        return self.extra[key]

    def __iter__(self) -> Iterator[str]:
        return (p.name for p in PARAMS if p.name in self)

    def __len__(self) -> int:
        return len(_FIELDS) + len(self.extra)

    def __contains__(self, key: object) -> bool:
        return (key != "extra" and key in _FIELDS) or key in self.extra


_FIELDS = frozenset(f.name for f in dataclasses.fields(RunConfig)) - {"extra"}
