"""Refusals of a parameter change (tether_sim.nodes.params.check_update / answer_set_parameters): the reason
names the parameter that was changed and says what to write, in the schema's words."""

from __future__ import annotations

from rclpy.parameter import Parameter

from tether_sim.config.schema import PARAM_BY_NAME, defaults
from tether_sim.nodes.params import answer_set_parameters, descriptor
from tether_sim.nodes.simulator import build


def test_a_cross_field_refusal_names_the_changed_parameter_first():
    res = answer_set_parameters(defaults(), [Parameter("mass_kg", value=5.0)], build=build)
    assert not res.successful
    assert res.reason.startswith("mass_kg: refused: with mass_kg = 5.0, rho_day_kg_m3: gives C_i"), res.reason


def test_an_integer_for_a_double_says_write_a_float():
    res = answer_set_parameters(defaults(), [Parameter("mass_kg", value=5)], build=build)
    assert not res.successful
    assert res.reason == "mass_kg: must be a floating-point number, got the integer 5 (ROS 2 types it as an " \
                         "integer: write 5.0)"


def test_a_valid_change_is_accepted_and_descriptors_let_the_schema_judge_the_type():
    assert answer_set_parameters(defaults(), [Parameter("mass_kg", value=25.0)], build=build).successful
    d = descriptor(PARAM_BY_NAME["mass_kg"])
    assert d.dynamic_typing and d.type == Parameter.Type.DOUBLE.value
