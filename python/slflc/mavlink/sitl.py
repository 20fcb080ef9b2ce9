"""``slflc sitl``: the simulated tricopter exposed as a MAVLink autopilot.

It speaks enough of PX4 (or ArduPilot) for the offboard runtime: HEARTBEAT with modes and the
armed flag, LOCAL_POSITION_NED and ATTITUDE_QUATERNION from its motion-capture model, mode
changes and arming by COMMAND_LONG, and SET_ATTITUDE_TARGET (attitude + normalised thrust) in
OFFBOARD / GUIDED_NOGPS. Outside offboard it holds position (or lands) with the core's FLC, and it
leaves offboard for hold when set-points stop for `offboard_timeout` seconds (PX4's COM_OF_LOSS_T).

Clock: real time (optionally sped up) or lockstep, where each received set-point advances the
simulation by one estimate period (and a silent link lets it run on at 20 Hz of wall time).
"""

from __future__ import annotations

import math
import signal
import time
from dataclasses import dataclass

from slflc import _core, flight
from slflc.mavlink import frames, modes
from slflc.mavlink.link import MAV, Link
from slflc.scenario import Scenario

LAND_SPEED = 0.5  # m/s
LOCKSTEP_IDLE = 0.05  # s of wall time after which a silent lockstep simulation steps on its own


@dataclass
class SitlOptions:
    connection: str = "udpout:127.0.0.1:14540"
    autopilot: str = "px4"            # or "ardupilot"
    lockstep: bool = False
    speed: float = 1.0                # simulated seconds per wall second (real-time clock)
    estimate_rate: float = 100.0      # Hz of LOCAL_POSITION_NED / ATTITUDE_QUATERNION
    hover_thrust: float = 0.5
    offboard_timeout: float = 1.0     # s (PX4 COM_OF_LOSS_T)
    guid_options: int = 8             # ArduPilot GUID_OPTIONS
    duration: float | None = None     # stop after this much simulated time
    system_id: int = 1
    mocap_connection: str | None = None  # also stream ATT_POS_MOCAP here, as a mocap bridge would


class SimulatedAutopilot:
    def __init__(self, scenario: Scenario, options: SitlOptions):
        self.scenario = scenario
        self.options = options
        self.autopilot = modes.PX4 if options.autopilot == "px4" else modes.ARDUPILOT
        self.vehicle = _core.SimulatedVehicle(flight.flight_config(scenario, "flc"))
        self.hold_controller = flight.position_controller(scenario, "flc")
        self.link = Link(options.connection, options.system_id, 1)
        self.mocap = Link(options.mocap_connection, 200, 1) if options.mocap_connection else None
        self.mode = "posctl" if self.autopilot == modes.PX4 else "loiter"
        self.armed = True
        self.setpoint = None           # core AttitudeThrustCommand from the last SET_ATTITUDE_TARGET
        self.setpoint_wall = -math.inf
        self.setpoint_sim = -math.inf
        self.hold_point = self.vehicle.position
        self.mass = flight.model_mass(scenario)
        self.period = 1.0 / options.estimate_rate
        self.events: list[str] = []
        self.last_heartbeat = -math.inf
        self.last_heartbeat_wall = -math.inf
        self.land_start = 0.0

    # ---- what the vehicle does -------------------------------------------------------------
    def offboard_name(self) -> str:
        return modes.offboard_mode(self.autopilot)

    def set_mode(self, name: str) -> bool:
        if name == self.offboard_name():
            # PX4 refuses offboard unless set-points are already streaming
            if time.monotonic() - self.setpoint_wall > 0.5:
                return False
        if name in ("loiter", "posctl", "poshold", "land"):
            self.hold_point = self.vehicle.position
        if name == "land":
            self.land_start = self.vehicle.time
        if name != self.mode:
            self.events.append(f"t={self.vehicle.time:.2f} mode {self.mode} -> {name}")
            self.last_heartbeat = -math.inf  # announce the new mode at once
        self.mode = name
        return True

    def command(self) -> _core.AttitudeThrustCommand:
        t = self.vehicle.time
        if self.mode == self.offboard_name() and self.setpoint is not None:
            if t - self.setpoint_sim > self.options.offboard_timeout:
                self.events.append(f"t={t:.2f} offboard set-points lost: hold")
                self.set_mode("loiter")
            else:
                return self.setpoint
        estimate = self.vehicle.estimate()
        reference = _core.PositionReference()
        x, y, z = self.hold_point
        if self.mode == "land":
            z = max(-1.0, self.hold_point[2] - LAND_SPEED * (t - self.land_start))
            reference.velocity = (0.0, 0.0, -LAND_SPEED if z > -1.0 else 0.0)
        reference.position = (x, y, z)
        return self.hold_controller.update(estimate, reference, self.period)

    # ---- MAVLink ---------------------------------------------------------------------------
    def handle(self, msg) -> bool:
        """Returns True for a set-point (which advances a lockstep clock)."""
        kind = msg.get_type()
        if kind == "SET_ATTITUDE_TARGET" and msg.target_system == self.options.system_id:
            roll_n, pitch_n, yaw_n = frames.euler_from_quaternion(msg.q)
            roll, pitch, yaw = frames.attitude_ned_to_core(roll_n, pitch_n, yaw_n)
            thrust = msg.thrust
            if not all(math.isfinite(v) for v in (roll, pitch, yaw, thrust)):
                return False
            force = frames.force_from_thrust(max(0.0, min(1.0, thrust)), self.mass, 9.81,
                                             self.options.hover_thrust)
            self.setpoint = _core.AttitudeThrustCommand(roll, pitch, yaw, force)
            self.setpoint_wall = time.monotonic()
            self.setpoint_sim = self.vehicle.time
            return True
        if kind == "COMMAND_LONG" and msg.target_system == self.options.system_id:
            result = MAV.MAV_RESULT_UNSUPPORTED
            if msg.command == MAV.MAV_CMD_DO_SET_MODE:
                name = modes.decode_set_mode(self.autopilot, msg.param2, msg.param3)
                result = MAV.MAV_RESULT_DENIED
                if name is not None and self.set_mode(name):
                    result = MAV.MAV_RESULT_ACCEPTED
            elif msg.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
                self.armed = msg.param1 > 0.5
                result = MAV.MAV_RESULT_ACCEPTED
            self.link.send(self.link.mav.command_ack_encode(msg.command, result))
        elif kind == "PARAM_REQUEST_READ" and self.autopilot == modes.ARDUPILOT:
            pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
            if pid.rstrip("\x00") == "GUID_OPTIONS":
                self.link.send(self.link.mav.param_value_encode(
                    b"GUID_OPTIONS", float(self.options.guid_options), MAV.MAV_PARAM_TYPE_INT32, 1, 0))
        return False

    def publish(self) -> None:
        # heartbeat at 1 Hz of the simulation's clock and at least 1 Hz of wall time
        now, wall = self.vehicle.time, time.monotonic()
        if now - self.last_heartbeat >= 1.0 or wall - self.last_heartbeat_wall >= 1.0:
            self.last_heartbeat, self.last_heartbeat_wall = now, wall
            base = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            custom = (modes.px4_custom_mode(self.mode) if self.autopilot == modes.PX4
                      else modes.ARDUPILOT_MODES[self.mode])
            self.link.send(self.link.mav.heartbeat_encode(
                MAV.MAV_TYPE_TRICOPTER, self.autopilot, base, custom, MAV.MAV_STATE_ACTIVE))
        e = self.vehicle.estimate()
        boot_ms = int(round(self.vehicle.time * 1000))
        pos = frames.core_to_ned(e.position)
        vel = frames.core_to_ned(e.velocity)
        if not all(math.isfinite(v) for v in pos + vel):
            pos = vel = (math.nan,) * 3  # a sensor fault travels on as NaN, as a real link would
        self.link.send(self.link.mav.local_position_ned_encode(boot_ms, *pos, *vel))
        q = frames.quaternion_from_euler(*frames.attitude_core_to_ned(e.roll, e.pitch, e.yaw))
        p, qr, r = frames.rates_frd_to_core(*e.rates)  # the map is its own inverse
        self.link.send(self.link.mav.attitude_quaternion_encode(boot_ms, *q, p, qr, r))
        if self.mocap is not None:
            self.mocap.send(self.mocap.mav.att_pos_mocap_encode(boot_ms * 1000, q, *pos))

    def run(self) -> str:
        o = self.options
        end = o.duration if o.duration is not None else math.inf
        next_wall = time.monotonic()
        stopped: list[str] = []
        handlers = {s: signal.signal(s, lambda n, f: stopped.append(signal.Signals(n).name))
                    for s in (signal.SIGINT, signal.SIGTERM)}
        self.publish()
        try:
            while self.vehicle.time < end:
                if stopped:
                    return f"stopped by {stopped[0]} at t = {self.vehicle.time:.2f} s"
                stepped = False
                if o.lockstep:
                    deadline = time.monotonic() + LOCKSTEP_IDLE
                    while not stepped and time.monotonic() < deadline:
                        for msg in self.link.poll(max(0.0, deadline - time.monotonic())):
                            stepped = self.handle(msg) or stepped
                else:
                    next_wall += self.period / o.speed
                    while True:
                        remaining = next_wall - time.monotonic()
                        for msg in self.link.poll(max(0.0, remaining)):
                            self.handle(msg)
                        if remaining <= 0:
                            break
                if not self.vehicle.advance(self.command(), self.period):
                    self.publish()
                    return self.vehicle.exit_status
                if self.mode == "land" and self.vehicle.position[2] < 0.05:
                    self.armed = False
                    return f"landed at t = {self.vehicle.time:.2f} s"
                self.publish()
            return f"completed: reached {end:g} s"
        finally:
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            self.link.close()
            if self.mocap is not None:
                self.mocap.close()
