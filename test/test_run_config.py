"""tether_sim.config.run_config: one typed, frozen configuration per run, built from the schema."""

from __future__ import annotations

import dataclasses
import doctest
import json
import math
import typing

import pytest

import tether_sim.config.run_config as run_config
from tether_sim.config.run_config import RunConfig
from tether_sim.config.scenario import load_scenario
from tether_sim.config.schema import PARAMS, json_safe
from tether_sim.core.simulation import Simulation
from tether_sim.errors import ParameterError


def test_every_schema_parameter_is_a_typed_field_in_the_schemas_order():
    """A Param added to the schema needs its line in RunConfig (else it lands in ``extra``, and this fails)."""
    hints = typing.get_type_hints(RunConfig)
    fields = [f.name for f in dataclasses.fields(RunConfig) if f.name != "extra"]
    assert fields == [p.name for p in PARAMS]
    assert all(hints[p.name] is p.type for p in PARAMS)
    assert RunConfig.from_mapping({}).extra == {}


def test_defaults_live_in_the_schema_only():
    assert all(f.default is dataclasses.MISSING for f in dataclasses.fields(RunConfig) if f.name != "extra")
    cfg = RunConfig.from_mapping({})
    for p in PARAMS:
        v = cfg[p.name]
        assert v == p.default or (isinstance(v, float) and math.isnan(v) and math.isnan(p.default)), p.name
    assert math.isnan(cfg.initial_theta_deg)


def test_built_once_frozen_and_validated():
    cfg = RunConfig.from_mapping({"altitude_km": 170})
    assert cfg.altitude_km == 170.0 and isinstance(cfg.altitude_km, float)
    assert RunConfig.from_mapping(cfg) is cfg  # no second validation
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.altitude_km = 1.0  # type: ignore[misc]
    with pytest.raises(ParameterError, match="altitude_kmm: unknown parameter"):
        RunConfig.from_mapping({"altitude_kmm": 1.0})
    with pytest.raises(ParameterError, match="orbits"):
        cfg.replace(orbits=-1.0)
    assert cfg.replace(orbits=2.0).orbits == 2.0 and cfg.orbits == 12.0


def test_a_simulation_keeps_its_configuration_and_reports_it_as_before():
    values = load_scenario("paper_fig4")
    sim = Simulation(values)
    assert isinstance(sim.params, RunConfig) and sim.params["step_deg"] == values["step_deg"]
    assert json.dumps(json_safe(sim.params)) == json.dumps(json_safe(values))  # the CLI's "parameters" field


def test_module_example():
    assert doctest.testmod(run_config).failed == 0
