"""A scenario: the schema of its TOML file, the one reader and writer, the presets, the core's
structs configured from it and the stability of its loops. Imports only ``slflc.core``."""

from slflc.scenario.schema import (AIRFRAMES, LAW_LABELS, LAWS, VEHICLE_MODELS, Scenario, ScenarioError,
                                   airframe_preset, vehicle_model_preset)
from slflc.scenario.files import load_scenario, parse_scenario, scenario_toml, with_airframe
from slflc.scenario.configuration import axis_params, flight_config
from slflc.scenario.checks import check_law, check_scenario
from slflc.scenario.stability import AxisAnalysis, analyze, closed_loop, sampled_refusal
from slflc.scenario.overrides import fly_law, with_overrides

__all__ = [
    "AIRFRAMES", "LAW_LABELS", "LAWS", "VEHICLE_MODELS", "Scenario", "ScenarioError",
    "airframe_preset", "vehicle_model_preset", "load_scenario", "parse_scenario", "scenario_toml",
    "with_airframe", "axis_params", "flight_config", "check_law", "check_scenario", "AxisAnalysis",
    "analyze", "closed_loop", "sampled_refusal", "fly_law", "with_overrides",
]
