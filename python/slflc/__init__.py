"""slflc: simple-learning feedback-linearisation control (SL-FLC) for aerial robots.

The control laws and plants are C++ (``slflc._core``); Python configures, runs and reports. The
package is layered along the data flow (docs/architecture.md): ``slflc.core`` (laws, parameters),
``slflc.scenario`` (the scenario file and what the core makes of it), ``slflc.sim`` (flights and
their responses), then ``slflc.report``, ``slflc.experiments``, ``slflc.integrations``,
``slflc.vehicle``, ``slflc.paper`` and ``slflc.cli``. What this module names is the everyday API:

>>> import slflc
>>> axis = slflc.make_axis("sl_flc")
>>> response = slflc.simulate(slflc.Scenario(duration=2.0), "sl_flc")
"""

from slflc._core import (
    AxisLimits,
    AxisOutput,
    DobFlcAxis,
    DobFlcParams,
    FlcAxis,
    FlcIAxis,
    FlcIParams,
    FlcParams,
    IndiAxis,
    IndiParams,
    L1Axis,
    L1Params,
    PidEquivalentAxis,
    PidEquivalentParams,
    SlflcAxis,
    SlflcParams,
    StepStatus,
    check_params,
    pid_equivalent_of,
    simulate_second_order,
    stability_coefficients,
    stability_margin,
    stability_verdict,
)
from slflc.core import InputError, make_axis, make_params
from slflc.scenario import LAWS, Scenario, ScenarioError, analyze, load_scenario, parse_scenario
from slflc.sim import PositionCommand, PositionController, Response, ResponseSet, simulate, simulate_all

__version__ = "0.1.0"

__all__ = [
    # the laws, as the core binds them
    "AxisLimits", "AxisOutput", "DobFlcAxis", "DobFlcParams", "FlcAxis", "FlcIAxis", "FlcIParams",
    "FlcParams", "IndiAxis", "IndiParams", "L1Axis", "L1Params", "PidEquivalentAxis",
    "PidEquivalentParams", "SlflcAxis", "SlflcParams", "StepStatus", "check_params",
    "pid_equivalent_of", "simulate_second_order", "stability_coefficients", "stability_margin",
    "stability_verdict",
    # building them from plain values
    "make_axis", "make_params", "InputError",
    # scenarios
    "LAWS", "Scenario", "ScenarioError", "load_scenario", "parse_scenario", "analyze",
    # flying them
    "simulate", "simulate_all", "Response", "ResponseSet", "PositionController", "PositionCommand",
]
