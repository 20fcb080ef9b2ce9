"""``slflc fly``: the position controller of the core flying a PX4 or ArduPilot vehicle over
MAVLink, on a fixed-rate loop, with the checks a flight needs.

This module is the MAVLink transport of :class:`~slflc.vehicle.offboard.OffboardLoop` (the loop,
the supervisor, the core and the log, shared with the ROS 2 node): it reads the links within a
per-cycle budget of datagrams and time, so that no input rate can starve the loop, decodes the
estimates and the autopilot's heartbeats, and sends SET_ATTITUDE_TARGET and DO_SET_MODE.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.controlled_flight import ControlledFlight, core_estimate  # noqa: F401 (re-exported)
from slflc.vehicle.estimate_stream import (PENDING_ESTIMATES, Estimate, EstimateSample,  # noqa: F401
                                           LoopCounters)
from slflc.vehicle.link import MAV, Link
from slflc.vehicle.offboard import (PRIORITY_FIFO, PRIORITY_NICE, FlightResult,  # noqa: F401
                                    OffboardLoop, raise_priority)
from slflc.scenario.schema import Scenario

_ControlledFlight = ControlledFlight  # the name the tests knew it by

COMPANION_SYSTEM = 245
COMPANION_COMPONENT = MAV.MAV_COMP_ID_ONBOARD_COMPUTER
READ_DATAGRAMS_PER_CYCLE = 1024  # datagrams read from a link between two deadlines at most
READ_TIME_FRACTION = 0.5         # of the period spent reading at most
READ_CHUNK = 16                  # datagrams per poll, between two looks at the budget
AUTOPILOT_ESTIMATES = ("LOCAL_POSITION_NED", "ODOMETRY")   # what the autopilot's link may give
MOCAP_ESTIMATES = ("ODOMETRY", "ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE")  # the mocap link's


@dataclass
class RuntimeOptions:
    connection: str = "udpin:0.0.0.0:14540"
    law: str = "sl_flc"
    log_path: str = "flight.csv"
    clock: str = "wall"              # "wall": own fixed-rate timer; "vehicle": one cycle per estimate
    duration: float | None = None    # s of trajectory; default: the scenario's
    target_system: int = 1
    heartbeat_timeout: float = 10.0
    mode_timeout: float = 5.0
    stream_before_switch: float = 1.0
    link_timeout: float = 0.5
    quiet: bool = False
    mocap_connection: str | None = None  # a motion-capture stream on its own link
    mocap_velocity_tau: float = 0.03     # s, filter on differenced mocap positions
    signing_key: bytes | None = None
    priority: str = "normal"             # "high" (nice -10) or "realtime" (SCHED_FIFO): `slflc fly`'s is high


class OffboardRuntime(OffboardLoop):
    """The offboard loop on MAVLink links (the autopilot's, and optionally a motion-capture one)."""

    def __init__(self, scenario: Scenario, options: RuntimeOptions):
        super().__init__(scenario, options)
        try:
            self.link = Link(options.connection, COMPANION_SYSTEM, COMPANION_COMPONENT,
                             peer_system=options.target_system, signing_key=options.signing_key)
            # with an external motion-capture stream, position, velocity and attitude come from it
            self.mocap = (Link(options.mocap_connection, COMPANION_SYSTEM, COMPANION_COMPONENT,
                               lock_on_autopilot=False)
                          if options.mocap_connection else None)
        except ValueError:
            self.log.close()
            raise
        self.guid_options: float | None = None
        self._last_heartbeat = -math.inf
        self._last_param_request = -math.inf
        self._param_wait_since: float | None = None

    # ---- input ------------------------------------------------------------------------------
    def read_until(self, deadline: float) -> None:
        """Read the links until `deadline`, within the cycle's budget; then sleep to it."""
        started = time.monotonic()
        budget_time = READ_TIME_FRACTION * self.period
        links = [link for link in (self.link, self.mocap) if link is not None]
        read_before = sum(link.counters.datagrams for link in links)
        while True:
            now = time.monotonic()
            if now >= deadline:
                return
            datagrams = sum(link.counters.datagrams for link in links) - read_before
            if datagrams >= READ_DATAGRAMS_PER_CYCLE or now - started >= budget_time:
                self.loop.read_budget_hits += 1
                time.sleep(max(0.0, deadline - now))
                return
            for i, link in enumerate(links):
                wait = max(0.0, deadline - time.monotonic()) if i == len(links) - 1 else 0.0
                messages = link.poll(wait, READ_CHUNK)
                if link is self.mocap:
                    self.take_mocap(messages)
                else:
                    self.take_autopilot(messages)

    def read_for_estimate(self, timeout: float) -> None:
        """Vehicle clock: read until a fresh estimate arrives (or the timeout passes)."""
        deadline = time.monotonic() + timeout
        stamp = self.estimate.stamp
        while time.monotonic() < deadline and self.signal is None:
            if self.mocap is not None:
                self.take_mocap(self.mocap.poll(0.0, READ_CHUNK))
            wait = 0.002 if self.mocap is not None else max(0.0, deadline - time.monotonic())
            self.take_autopilot(self.link.poll(wait, READ_CHUNK))
            if self.estimate.stamp != stamp and not (math.isnan(stamp) and math.isnan(self.estimate.stamp)):
                return

    def take_autopilot(self, messages) -> None:
        for msg in messages:
            self.last_autopilot_message = time.monotonic()
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                self.take_mode(msg.autopilot, modes.mode_name(msg.autopilot, msg.custom_mode))
            elif kind == "COMMAND_ACK" and msg.command == MAV.MAV_CMD_DO_SET_MODE:
                self.mode_denied = msg.result != MAV.MAV_RESULT_ACCEPTED
            elif kind in AUTOPILOT_ESTIMATES:
                if self.mocap is None:  # else the external stream is the estimate
                    self.take_estimate(frames.decode_estimate(msg), rates=True)
            elif kind == "ATTITUDE_QUATERNION":
                rates = (msg.rollspeed, msg.pitchspeed, msg.yawspeed)
                if self.mocap is not None:
                    self.take_rates(rates)
                else:
                    self.take_attitude((msg.q1, msg.q2, msg.q3, msg.q4), rates)
            elif kind == "PARAM_VALUE":
                pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
                if pid.rstrip("\x00") == "GUID_OPTIONS":
                    self.guid_options = msg.param_value

    def take_mocap(self, messages) -> None:
        """ODOMETRY (with velocity) or ATT_POS_MOCAP / VISION_POSITION_ESTIMATE (velocity from a
        filtered difference of positions) from the motion-capture link."""
        for msg in messages:
            if msg.get_type() in MOCAP_ESTIMATES:
                self.take_estimate(frames.decode_estimate(msg), rates=False)


    # ---- output -----------------------------------------------------------------------------
    def send_heartbeat(self, now: float) -> None:
        if now - self._last_heartbeat >= 1.0:
            self._last_heartbeat = now
            self.link.send(self.link.mav.heartbeat_encode(
                MAV.MAV_TYPE_ONBOARD_CONTROLLER, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE))

    def target(self) -> tuple[int, int]:
        return self.options.target_system, self.link.peer_component or 1

    def send_setpoint(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        q = frames.quaternion_from_euler(*frames.attitude_core_to_ned(roll, pitch, yaw))
        boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
        # type_mask 7: ignore the body rates; attitude and thrust are used
        self.link.send(self.link.mav.set_attitude_target_encode(
            boot_ms, *self.target(), 7, q, 0.0, 0.0, 0.0, thrust))

    def request_mode(self, role: str) -> None:
        name = modes.role_mode(self.autopilot, role)
        self.link.send(modes.set_mode_command(self.link.mav, *self.target(), self.autopilot, name))

    # ---- preconditions ----------------------------------------------------------------------
    def preconditions(self, now: float) -> tuple[bool, str | None]:
        """(ready, refusal): on ArduPilot, GUID_OPTIONS must make the thrust field a thrust."""
        if self.autopilot != modes.ARDUPILOT:
            return self.autopilot is not None, None
        if self.guid_options is None:
            if self._param_wait_since is None:
                self._param_wait_since = now
            if now - self._param_wait_since > 3.0:
                return False, ("GUID_OPTIONS: no answer from the autopilot; cannot confirm that "
                               "SET_ATTITUDE_TARGET's thrust is a thrust")
            if now - self._last_param_request >= 0.3:
                self._last_param_request = now
                self.link.send(self.link.mav.param_request_read_encode(
                    *self.target(), b"GUID_OPTIONS", -1))
            return False, None
        if not int(self.guid_options) & modes.ARDUPILOT_THRUST_OPTION:
            return False, (f"GUID_OPTIONS: is {int(self.guid_options)}, bit 3 (value 8) must be set "
                           "so that ArduPilot reads the thrust field as thrust, not as a climb rate")
        return True, None

    # ---- the flight -------------------------------------------------------------------------

    # ---- what the loop asks of its transport ------------------------------------------------
    def waiting_text(self) -> str:
        return f"waiting for an autopilot heartbeat on {self.options.connection}"

    def connection_text(self) -> str:
        name = "PX4" if self.autopilot == modes.PX4 else "ArduPilot"
        peer = self.link.peer
        where = f" at {peer[0]}:{peer[1]}" if peer else ""
        return (f"connected to {name} (system {self.options.target_system}, component "
                f"{self.link.peer_component}){where}")

    def transport_counters(self) -> dict:
        return {f"link_{k}": v for k, v in vars(self.link.counters).items()}

    def status_note(self, status: str) -> str:
        refused = self.link.counters.bad_signature
        if refused and self.autopilot is None:  # say why the autopilot was never heard
            status += (f" ({refused} frames refused for their signature: unsigned, or signed with "
                       "another key; use the same --signing-key on both ends)")
        return status

    def close_transport(self) -> None:
        self.link.close()
        if self.mocap is not None:
            self.mocap.close()
