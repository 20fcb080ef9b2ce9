"""Flying a scenario in the simulator: the flight, its response, its metrics and exit status, and the
Python position controller."""

from slflc.sim.flight import (abs_z_error, euclidean_error, metrics, simulate, simulate_all,
                              simulate_many)
from slflc.sim.response import Response, ResponseSet
from slflc.sim.status import BAD_INPUT, COMPLETED, FAILED, flight_exit_code
from slflc.sim.position_controller import PositionCommand, PositionController

__all__ = [
    "abs_z_error", "euclidean_error", "metrics", "simulate", "simulate_all", "simulate_many", "Response",
    "ResponseSet", "BAD_INPUT", "COMPLETED", "FAILED", "flight_exit_code", "PositionCommand",
    "PositionController",
]
