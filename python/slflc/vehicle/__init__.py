"""Flying over MAVLink: the offboard runtime (``slflc fly``) and a simulated vehicle that speaks
MAVLink to rehearse it (``slflc sitl``)."""

from slflc.vehicle.link import Link
from slflc.vehicle.supervisor import FlightSupervisor, SupervisorConfig
from slflc.vehicle.runtime import OffboardRuntime, RuntimeOptions
from slflc.vehicle.sitl import SimulatedAutopilot, SitlOptions
from slflc.vehicle.flight_log import read_log, response_from_log

__all__ = [
    "Link", "FlightSupervisor", "SupervisorConfig", "OffboardRuntime", "RuntimeOptions",
    "SimulatedAutopilot", "SitlOptions", "read_log", "response_from_log",
]
