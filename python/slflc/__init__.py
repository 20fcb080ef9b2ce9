"""slflc: simple-learning feedback-linearisation control (SL-FLC) for aerial robots.

The control laws and plants are C++ (``slflc._core``); Python configures, runs and reports.
"""

from slflc._core import (  # noqa: F401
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
from slflc.core.laws import make_axis, make_params  # noqa: F401
from slflc.sim.position_controller import PositionCommand, PositionController  # noqa: F401
from slflc.sim.response import Response  # noqa: F401

__version__ = "0.1.0"
