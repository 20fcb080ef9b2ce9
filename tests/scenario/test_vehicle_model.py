"""A vehicle model's preset fills every [unmodelled] key the scenario does not set itself; a
scenario's dump reads back as the same scenario; one that names a preset and flies none of it is
refused in one line naming vehicle_model (the trap of issue 22: a model_dump() of an idealised
scenario, which writes every [unmodelled] key as 0, set to "calibrated")."""

import sys

import pytest

from slflc.scenario.files import parse_scenario, scenario_toml
from slflc.scenario.schema import Scenario, ScenarioError, vehicle_model_preset

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

PRESET = vehicle_model_preset("calibrated")


def test_the_preset_fills_every_key_the_scenario_leaves_out_and_only_those_count_as_set():
    s = parse_scenario({"vehicle_model": "calibrated", "unmodelled": {"setpoint_delay": 0.0}})
    assert s.unmodelled.setpoint_delay == 0.0
    for key, value in PRESET.items():
        if key != "setpoint_delay":
            assert getattr(s.unmodelled, key) == value, key
    assert s.model_dump(exclude_unset=True)["unmodelled"] == {"setpoint_delay": 0.0}


@pytest.mark.parametrize("data", [
    {}, {"vehicle_model": "calibrated"},
    {"vehicle_model": "calibrated", "unmodelled": {"setpoint_delay": 0.0, "dropout_rate": 0.1}},
    {"vehicle_model": "ideal", "unmodelled": {"velocity_noise": 0.01}}])
def test_a_dump_reads_back_as_the_same_scenario(data):
    s = parse_scenario(data)
    for dumped in (s.model_dump(), s.model_dump(exclude_unset=True)):
        assert Scenario.model_validate(dumped) == s
        assert parse_scenario(tomllib.loads(scenario_toml(dumped))) == s


def test_a_dumped_idealised_scenario_named_calibrated_is_refused_naming_the_key():
    data = Scenario().model_dump()  # every [unmodelled] key written, as the idealised vehicle's
    data["vehicle_model"] = "calibrated"
    with pytest.raises(ScenarioError) as raised:
        parse_scenario(data, "dumped.toml")
    message = str(raised.value)
    assert message.startswith('dumped.toml: vehicle_model: "calibrated" flies none of its preset')
    assert "\n" not in message and all(key in message for key in PRESET)
    # the same dump written without the keys it never set takes the preset
    data = Scenario().model_dump(exclude_unset=True)
    data["vehicle_model"] = "calibrated"
    assert parse_scenario(data).unmodelled.setpoint_delay == PRESET["setpoint_delay"]


def test_a_preset_keeps_what_it_flies_when_one_key_matches():
    """Setting every key, one of them to the preset's value, flies that much of the preset."""
    ideal = Scenario().unmodelled
    unmodelled = {key: getattr(ideal, key) for key in PRESET} | {"gyro_vibration": PRESET["gyro_vibration"]}
    s = parse_scenario({"vehicle_model": "calibrated", "unmodelled": unmodelled})
    assert s.unmodelled.gyro_vibration == PRESET["gyro_vibration"] and s.unmodelled.setpoint_delay == 0


def test_changing_the_vehicle_model_takes_the_new_models_values():
    s = Scenario(vehicle_model="calibrated", unmodelled={"dropout_rate": 0.1})
    s.vehicle_model = "ideal"
    assert s.unmodelled.setpoint_delay == 0.0 and s.unmodelled.dropout_rate == 0.1
    s.vehicle_model = "calibrated"
    assert s.unmodelled.setpoint_delay == PRESET["setpoint_delay"]
