"""``slflc sitl``: the simulated tricopter as a MAVLink autopilot that behaves like PX4 (or
ArduCopter) towards whatever talks to it: ``slflc fly``, MAVSDK, MAVProxy, a user's own scripts.

What it speaks:

- **Telemetry**: HEARTBEAT (the airframe's MAV_TYPE: TRICOPTER, QUADROTOR or HEXAROTOR; armed flag, a system_status that follows the
  state), SYS_STATUS, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT and
  GPS_RAW_INT about a fixed origin, EXTENDED_SYS_STATE (landed state), HOME_POSITION,
  BATTERY_STATUS, AUTOPILOT_VERSION; rates settable by SET_MESSAGE_INTERVAL, any of them on
  demand by MAV_CMD_REQUEST_MESSAGE; TIMESYNC answered.
- **Commands** (COMMAND_LONG or COMMAND_INT, acknowledged to the sender): DO_SET_MODE with PX4's
  whole custom_mode encoding or ArduCopter's mode table (a mode the simulator cannot fly is
  DENIED, never a crash), arming and disarming as the autopilots do it (no disarm in the air
  unless forced with 21196), NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH.
- **Parameters** (list, read, set) for the settings the README tells users to make, each taking
  effect: PX4 ``MPC_THR_HOVER``, ``COM_OF_LOSS_T``, ``COM_OBL_RC_ACT``, ``MIS_TAKEOFF_ALT``,
  ``MPC_LAND_SPEED``; ArduPilot ``GUID_OPTIONS``, ``MOT_THST_HOVER``, ``PILOT_TKOFF_ALT``,
  ``LAND_SPEED``. PX4 sends integers bytewise in the float field, ArduPilot casts them.
- **Set-points**: SET_ATTITUDE_TARGET with its type_mask honoured (attitude, body rates,
  thrust; a zero or non-unit quaternion is rejected and counted) in OFFBOARD (PX4) or GUIDED /
  GUIDED_NOGPS (ArduPilot); SET_POSITION_TARGET_LOCAL_NED position, velocity and acceleration
  set-points in OFFBOARD or GUIDED, flown by the core's FLC as PX4's offboard does. An unusable
  set-point is answered with a STATUSTEXT and counted, never dropped silently.

Outside offboard it holds position, lands, returns or takes off with the core's FLC. Landing ends
on the ground, disarmed, and the process keeps serving; ``on_ground`` starts it there. Set-points
that stop for COM_OF_LOSS_T seconds end offboard with COM_OBL_RC_ACT's action.

Clock: real time (optionally sped up) or lockstep, where each received set-point advances the
simulation by one estimate period (and a silent link lets it run on at 20 Hz of wall time).
"""

from __future__ import annotations

import math
import signal
import struct
import time

from slflc import _core
from slflc.sim import flight
from slflc.sim.status import COMPLETED
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.link import MAV, Link
from slflc.vehicle.simulated_flight import (  # noqa: F401 (the names users knew from here)
    BATTERY_CAPACITY_MAH, BATTERY_CELLS, CLIMB_ACCELERATION, CLIMB_SPEED, CRASH_SPEED,
    CRUISE_ACCELERATION, CRUISE_SPEED, EARTH_RADIUS, FLYABLE, FORCED_DISARM, HOLD_MODES,
    LOCKSTEP_IDLE, ORIGIN, PX4_OFFBOARD_LOSS, REST_HEIGHT, RTL_MODES, SETPOINT_MODES,
    SETPOINT_STREAM, TAKEOFF_SPEED, Counters, Parameter, Setpoint, SimulatedFlight, SitlOptions,
    approach_params, parameter_table)
from slflc.vehicle.mission import MISSION_MODE
from slflc.scenario.schema import Scenario


# Sensors SYS_STATUS reports present, enabled and healthy (MAV_SYS_STATUS_SENSOR bits).
SENSORS = (MAV.MAV_SYS_STATUS_SENSOR_3D_GYRO | MAV.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | MAV.MAV_SYS_STATUS_SENSOR_3D_MAG | MAV.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | MAV.MAV_SYS_STATUS_SENSOR_GPS | MAV.MAV_SYS_STATUS_SENSOR_VISION_POSITION
           | MAV.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL | MAV.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | MAV.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL | MAV.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
           | MAV.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | MAV.MAV_SYS_STATUS_SENSOR_BATTERY
           | MAV.MAV_SYS_STATUS_AHRS | MAV.MAV_SYS_STATUS_PREARM_CHECK)
CAPABILITIES = (MAV.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | MAV.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | MAV.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | MAV.MAV_PROTOCOL_CAPABILITY_COMMAND_INT | MAV.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | MAV.MAV_PROTOCOL_CAPABILITY_MISSION_INT)

# SET_ATTITUDE_TARGET type_mask bits
IGNORE_ROLL_RATE, IGNORE_PITCH_RATE, IGNORE_YAW_RATE = 1, 2, 4
IGNORE_THRUST, IGNORE_ATTITUDE = 64, 128
# SET_POSITION_TARGET_LOCAL_NED type_mask bits
IGNORE_POSITION = (1, 2, 4)
IGNORE_VELOCITY = (8, 16, 32)
IGNORE_ACCELERATION = (64, 128, 256)
FORCE_SETPOINT = 512

# Default interval (s) of each message sent on a schedule; the estimate messages go at the
# estimate rate. SET_MESSAGE_INTERVAL changes them.
DEFAULT_INTERVALS = {
    "HEARTBEAT": 1.0, "SYS_STATUS": 0.5, "EXTENDED_SYS_STATE": 0.2, "HOME_POSITION": 2.0,
    "GLOBAL_POSITION_INT": 0.02, "GPS_RAW_INT": 0.2, "ATTITUDE": 0.02, "BATTERY_STATUS": 1.0,
    "MISSION_CURRENT": 1.0,
}
ESTIMATE_MESSAGES = ("LOCAL_POSITION_NED", "ATTITUDE_QUATERNION")


def encode_param(autopilot: int, p: Parameter) -> float:
    """PX4 puts an integer's bytes in the float field; ArduPilot casts the value."""
    if p.kind == MAV.MAV_PARAM_TYPE_INT32 and autopilot == modes.PX4:
        return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
    return float(p.value)


def decode_param(autopilot: int, value: float, kind: int) -> float:
    if kind == MAV.MAV_PARAM_TYPE_INT32 and autopilot == modes.PX4:
        return struct.unpack("<i", struct.pack("<f", value))[0]
    return value


class MavlinkTelemetry:
    """What the simulated autopilot sends on its link (a mixin of :class:`SimulatedAutopilot`):
    the telemetry streams, on demand and on a schedule, status texts and parameters."""

    def statustext(self, text: str, severity: int = MAV.MAV_SEVERITY_WARNING) -> None:
        self.events.append(f"t={self.vehicle.time:.2f} {text}")
        self.link.send(self.link.mav.statustext_encode(severity, text.encode()[:50]))

    def send_param(self, name: str) -> None:
        names = list(self.params)
        p = self.params[name]
        self.link.send(self.link.mav.param_value_encode(
            name.encode(), encode_param(self.autopilot, p), p.kind, len(names), names.index(name)))

    @staticmethod
    def message_name(message_id: float) -> str | None:
        if not math.isfinite(message_id):
            return None
        entry = MAV.mavlink_map.get(int(message_id))
        return entry.msgname if entry is not None else None

    def set_interval(self, name: str | None, interval_us: float) -> int:
        if name not in self.intervals and name not in ESTIMATE_MESSAGES:
            return MAV.MAV_RESULT_DENIED
        if name in ESTIMATE_MESSAGES:
            return MAV.MAV_RESULT_ACCEPTED  # streamed at the estimate rate
        if interval_us == 0:
            self.intervals[name] = DEFAULT_INTERVALS[name]
        elif interval_us < 0:
            self.intervals[name] = math.inf
        else:
            self.intervals[name] = max(interval_us / 1e6, self.period)
        self.next_send[name] = 0.0
        return MAV.MAV_RESULT_ACCEPTED

    def send_named(self, name: str | None) -> int:
        builder = self.builders.get(name)
        message = builder() if builder is not None else None
        if message is None:
            return MAV.MAV_RESULT_DENIED
        self.link.send(message)
        return MAV.MAV_RESULT_ACCEPTED

    def finite_estimate(self):
        """The estimate, or None during a sensor fault (NaN), when the integer-coded
        messages (GLOBAL_POSITION_INT, GPS_RAW_INT, ATTITUDE) are not sent."""
        e = self.vehicle.estimate()
        values = (*e.position, *e.velocity, e.roll, e.pitch, e.yaw, *e.rates)
        return e if all(math.isfinite(v) for v in values) else None

    def boot_ms(self) -> int:
        return int(round(self.vehicle.time * 1000)) & 0xFFFFFFFF

    def heartbeat(self):
        base = MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (MAV.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        status = (MAV.MAV_STATE_CRITICAL if self.crashed else
                  MAV.MAV_STATE_ACTIVE if self.armed else MAV.MAV_STATE_STANDBY)
        mav_type = _core.airframes[self.scenario.vehicle.airframe]["mav_type"]
        return self.link.mav.heartbeat_encode(mav_type, self.autopilot, base,
                                              modes.custom_mode(self.autopilot, self.mode), status)

    def battery_state(self) -> tuple[float, float, int]:
        remaining = max(0.0, 1.0 - self.consumed_mah / BATTERY_CAPACITY_MAH)
        voltage = BATTERY_CELLS * (3.5 + 0.7 * remaining)
        current = 0.5 if self.landed else 20.0
        return voltage, current, int(round(100 * remaining))

    def sys_status(self):
        voltage, current, remaining = self.battery_state()
        # the geofence bit is healthy (no breach) though no fence is present, as ArduPilot
        # reports it: ground stations read a clear health bit as a breach
        return self.link.mav.sys_status_encode(SENSORS, SENSORS, SENSORS | MAV.MAV_SYS_STATUS_GEOFENCE, 200,
                                               int(voltage * 1000), int(current * 100), remaining,
                                               0, 0, 0, 0, 0, 0)

    def extended_sys_state(self):
        if self.landed:
            state = MAV.MAV_LANDED_STATE_ON_GROUND
        elif self.mode == "land":
            state = MAV.MAV_LANDED_STATE_LANDING
        elif self.mode == "takeoff":
            state = MAV.MAV_LANDED_STATE_TAKEOFF
        else:
            state = MAV.MAV_LANDED_STATE_IN_AIR
        return self.link.mav.extended_sys_state_encode(MAV.MAV_VTOL_STATE_MC, state)

    def geodetic(self, position) -> tuple[int, int, int]:
        north, east, down = frames.core_to_ned(position)
        lat = ORIGIN[0] + math.degrees(north / EARTH_RADIUS)
        lon = ORIGIN[1] + math.degrees(east / (EARTH_RADIUS * math.cos(math.radians(ORIGIN[0]))))
        return int(round(lat * 1e7)), int(round(lon * 1e7)), int(round((ORIGIN[2] - down) * 1000))

    def home_position(self):
        lat, lon, alt = self.geodetic(self.home)
        n, e, d = frames.core_to_ned(self.home)
        return self.link.mav.home_position_encode(lat, lon, alt, n, e, d, (1.0, 0.0, 0.0, 0.0),
                                                  0.0, 0.0, 0.0, int(self.vehicle.time * 1e6))

    def global_position(self):
        e = self.finite_estimate()
        if e is None:
            return None
        lat, lon, alt = self.geodetic(e.position)
        vn, ve, vd = frames.core_to_ned(e.velocity)
        heading = int(round(math.degrees(-e.yaw) % 360 * 100))
        return self.link.mav.global_position_int_encode(
            self.boot_ms(), lat, lon, alt, int(round((e.position[2] - self.home[2]) * 1000)),
            int(vn * 100), int(ve * 100), int(vd * 100), heading)

    def gps_raw(self):
        e = self.finite_estimate()
        if e is None:
            return None
        lat, lon, alt = self.geodetic(e.position)
        return self.link.mav.gps_raw_int_encode(int(self.vehicle.time * 1e6), MAV.GPS_FIX_TYPE_3D_FIX,
                                                lat, lon, alt, 80, 120, 0, 0, 14)

    def attitude(self):
        e = self.finite_estimate()
        if e is None:
            return None
        euler, rates = frames.attitude_to_mavlink(e.roll, e.pitch, e.yaw, e.rates)
        return self.link.mav.attitude_encode(self.boot_ms(), *euler, *rates)

    def battery(self):
        voltage, current, remaining = self.battery_state()
        cells = [int(voltage / BATTERY_CELLS * 1000)] * BATTERY_CELLS + [65535] * (10 - BATTERY_CELLS)
        return self.link.mav.battery_status_encode(
            0, MAV.MAV_BATTERY_FUNCTION_ALL, MAV.MAV_BATTERY_TYPE_LIPO, 2500, cells,
            int(current * 100), int(self.consumed_mah), -1, remaining)

    def autopilot_version(self):
        encoding = (MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE if self.autopilot == modes.PX4
                    else MAV.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
        version = (1 << 24) | (15 << 16) | (0 << 8) | 255 if self.autopilot == modes.PX4 else \
            (4 << 24) | (5 << 16) | (0 << 8) | 255
        return self.link.mav.autopilot_version_encode(
            CAPABILITIES | encoding, version, 0, 0, 0, b"slflc\0\0\0", [0] * 8, [0] * 8, 0, 0,
            0x5F1F1C)

    def publish(self) -> None:
        now, wall = self.vehicle.time, time.monotonic()
        self.mission.poll(wall)
        for name, interval in self.intervals.items():
            due = now >= self.next_send[name]
            if name == "HEARTBEAT" and wall - self.last_heartbeat_wall >= 1.0:
                due = True  # at least 1 Hz of wall time, also while a lockstep clock waits
            if due and math.isfinite(interval):
                self.next_send[name] = now + interval
                if name == "HEARTBEAT":
                    self.last_heartbeat_wall = wall
                message = self.builders[name]()
                if message is not None:
                    self.link.send(message)
        e = self.vehicle.estimate()
        boot_ms = self.boot_ms()
        pos = frames.core_to_ned(e.position)
        vel = frames.core_to_ned(e.velocity)
        if not all(math.isfinite(v) for v in pos + vel):
            pos = vel = (math.nan,) * 3  # a sensor fault travels on as NaN, as a real link would
        self.link.send(self.link.mav.local_position_ned_encode(boot_ms, *pos, *vel))
        euler, rates = frames.attitude_to_mavlink(e.roll, e.pitch, e.yaw, e.rates)
        q = frames.quaternion_from_euler(*euler)
        self.link.send(self.link.mav.attitude_quaternion_encode(boot_ms, *q, *rates))
        if self.mocap is not None:
            self.mocap.send(self.mocap.mav.att_pos_mocap_encode(boot_ms * 1000, q, *pos))



class SimulatedAutopilot(MavlinkTelemetry, SimulatedFlight):
    """The simulated vehicle as a MAVLink autopilot: telemetry streams, commands, parameters,
    missions and set-points over a :class:`~slflc.vehicle.link.Link`."""

    def __init__(self, scenario: Scenario, options: SitlOptions):
        super().__init__(scenario, options)
        self.link = Link(options.connection, options.system_id, MAV.MAV_COMP_ID_AUTOPILOT1,
                         lock_on_autopilot=False, signing_key=options.signing_key)
        self.mocap = (Link(options.mocap_connection, 200, 1, lock_on_autopilot=False)
                      if options.mocap_connection else None)
        self.mission.link = self.link
        self.intervals = dict(DEFAULT_INTERVALS)
        self.next_send = {name: 0.0 for name in self.intervals}
        self.last_heartbeat_wall = -math.inf
        self.builders = {"HEARTBEAT": self.heartbeat, "SYS_STATUS": self.sys_status,
                         "EXTENDED_SYS_STATE": self.extended_sys_state,
                         "HOME_POSITION": self.home_position,
                         "GLOBAL_POSITION_INT": self.global_position, "GPS_RAW_INT": self.gps_raw,
                         "ATTITUDE": self.attitude, "BATTERY_STATUS": self.battery,
                         "AUTOPILOT_VERSION": self.autopilot_version,
                         "MISSION_CURRENT": self.mission.current_message}

    def announce_mode(self) -> None:
        self.next_send["HEARTBEAT"] = 0.0  # announce the new mode at once

    # ---- MAVLink in ------------------------------------------------------------------------
    def for_me(self, msg) -> bool:
        system = getattr(msg, "target_system", 0)
        component = getattr(msg, "target_component", 0)
        return system in (0, self.options.system_id) and component in (0, MAV.MAV_COMP_ID_AUTOPILOT1)

    def handle(self, msg) -> bool:
        """Returns True for a set-point (which advances a lockstep clock)."""
        kind = msg.get_type()
        if kind.startswith("MISSION_"):
            if self.for_me(msg):
                self.mission.handle(msg)
            return False
        handler = {
            "SET_ATTITUDE_TARGET": self.on_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self.on_position_target,
            "COMMAND_LONG": self.on_command, "COMMAND_INT": self.on_command,
            "PARAM_REQUEST_READ": self.on_param_read, "PARAM_REQUEST_LIST": self.on_param_list,
            "PARAM_SET": self.on_param_set, "TIMESYNC": self.on_timesync,
        }.get(kind)
        if handler is None or not self.for_me(msg):
            return False
        try:
            return bool(handler(msg))
        except (ValueError, OverflowError, TypeError, KeyError) as exc:  # odd fields never stop it
            self.counters.bad_messages += 1
            self.statustext(f"{kind} ignored: {exc}")
            return False

    def reject_setpoint(self, why: str) -> bool:
        self.counters.rejected_setpoints += 1
        if self.counters.rejected_setpoints in (1, 10, 100, 1000):
            self.statustext(f"set-point rejected: {why} ({self.counters.rejected_setpoints} so far)")
        return False

    def on_attitude_target(self, msg) -> bool:
        mask = msg.type_mask
        previous = self.setpoint.command if self.setpoint and self.setpoint.kind == "attitude" else None
        if mask & IGNORE_THRUST:
            if previous is None:
                return self.reject_setpoint("thrust ignored before any thrust was given")
            force = previous.thrust
        else:
            if not (math.isfinite(msg.thrust) and -0.01 <= msg.thrust <= 1.01):
                return self.reject_setpoint(f"thrust {msg.thrust} outside [0, 1]")
            force = frames.force_from_thrust(max(0.0, min(1.0, msg.thrust)), self.mass,
                                             flight.GRAVITY, self.hover_thrust)
        rates = None
        if mask & IGNORE_ATTITUDE:
            used = [not mask & bit for bit in (IGNORE_ROLL_RATE, IGNORE_PITCH_RATE, IGNORE_YAW_RATE)]
            body = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
            if not all(math.isfinite(v) for v, u in zip(body, used) if u):
                return self.reject_setpoint("non-finite body rate")
            rates = frames.rates_frd_to_core(*(v if u else 0.0 for v, u in zip(body, used)))
            if previous is not None and self.setpoint.rates is not None:
                roll, pitch, yaw = previous.roll, previous.pitch, previous.yaw
            else:
                roll, pitch, yaw = self.vehicle.attitude
        else:
            q = tuple(msg.q)
            norm = math.sqrt(sum(v * v for v in q)) if all(math.isfinite(v) for v in q) else math.nan
            if not abs(norm - 1.0) < 1e-3:
                return self.reject_setpoint(f"attitude quaternion of norm {norm:.4g}")
            roll, pitch, yaw = frames.attitude_ned_to_core(*frames.euler_from_quaternion(q))
        self.setpoint = Setpoint("attitude", self.vehicle.time, time.monotonic(),
                                 command=_core.AttitudeThrustCommand(roll, pitch, yaw, force),
                                 rates=rates)
        self.counters.setpoints += 1
        return True

    def on_position_target(self, msg) -> bool:
        if self.mode == "guided_nogps":
            return self.reject_setpoint("position targets need GUIDED, not GUIDED_NOGPS")
        if msg.coordinate_frame != MAV.MAV_FRAME_LOCAL_NED:
            return self.reject_setpoint(f"coordinate_frame {msg.coordinate_frame} (only "
                                        "MAV_FRAME_LOCAL_NED is supported)")
        mask = msg.type_mask
        if mask & FORCE_SETPOINT:
            return self.reject_setpoint("force set-points are not supported")
        sp = Setpoint("position", self.vehicle.time, time.monotonic())
        groups = ((IGNORE_POSITION, (msg.x, msg.y, msg.z), sp.position),
                  (IGNORE_VELOCITY, (msg.vx, msg.vy, msg.vz), sp.velocity),
                  (IGNORE_ACCELERATION, (msg.afx, msg.afy, msg.afz), sp.acceleration))
        for bits, values, target in groups:
            core = frames.ned_to_core(values)
            for i, bit in enumerate(bits):
                if not mask & bit:
                    if not math.isfinite(core[i]):
                        return self.reject_setpoint("non-finite position target")
                    target[i] = core[i]
        if not mask & 1024 and math.isfinite(msg.yaw):
            sp.yaw = -msg.yaw
        if self.setpoint is None or self.setpoint.kind != "position":
            self.target = list(self.vehicle.position)
        self.setpoint = sp
        self.counters.position_setpoints += 1
        return True

    def on_command(self, msg) -> None:
        self.counters.commands += 1
        c, p = msg.command, (msg.param1, msg.param2, msg.param3, msg.param4)
        result = MAV.MAV_RESULT_UNSUPPORTED
        if c == MAV.MAV_CMD_DO_SET_MODE:
            name = modes.decode_set_mode(self.autopilot, p[1], p[2])
            result = MAV.MAV_RESULT_DENIED if name is None else self.set_mode(name)
        elif c == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self.arm(p[0] > 0.5, p[1] == FORCED_DISARM)
        elif c == MAV.MAV_CMD_NAV_TAKEOFF:
            result = self.takeoff(msg)
        elif c == MAV.MAV_CMD_NAV_LAND:
            result = self.set_mode("land")
        elif c == MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = self.set_mode("rtl")
        elif c == MAV.MAV_CMD_DO_REPOSITION:
            result = self.reposition(msg)
        elif c == MAV.MAV_CMD_DO_SET_MISSION_CURRENT:
            result = self.mission.set_current_command(p[0])
        elif c == MAV.MAV_CMD_MISSION_START:
            result = self.set_mode(MISSION_MODE[self.autopilot])
        elif c == MAV.MAV_CMD_REQUEST_MESSAGE:
            result = self.send_named(self.message_name(p[0]))
        elif c == MAV.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            result = self.send_named("AUTOPILOT_VERSION")
        elif c == MAV.MAV_CMD_GET_HOME_POSITION:
            result = self.send_named("HOME_POSITION")
        elif c == MAV.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self.set_interval(self.message_name(p[0]), p[1])
        if result == MAV.MAV_RESULT_UNSUPPORTED:
            self.counters.unsupported_commands += 1
            entry = MAV.enums["MAV_CMD"].get(c)
            self.event(f"command {entry.name if entry else c} is not supported")
        self.link.send(self.link.mav.command_ack_encode(
            c, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))

    def takeoff(self, msg) -> int:
        if not self.armed or not self.landed:
            self.statustext("takeoff refused: " + ("not armed" if not self.armed else "already flying"))
            return MAV.MAV_RESULT_DENIED
        altitude = msg.param7 if msg.get_type() == "COMMAND_LONG" else msg.z
        if math.isfinite(altitude) and altitude > 0:
            # PX4 reads an altitude above mean sea level, ArduCopter one above home
            above_home = altitude - ORIGIN[2] if self.autopilot == modes.PX4 else altitude
            if 0.5 <= above_home <= 100.0:
                key = "MIS_TAKEOFF_ALT" if self.autopilot == modes.PX4 else "PILOT_TKOFF_ALT"
                self.params[key].value = above_home if self.autopilot == modes.PX4 else above_home * 100
        if self.autopilot == modes.ARDUPILOT:
            if self.mode != "guided":
                self.statustext("takeoff refused: ArduCopter takes off in GUIDED")
                return MAV.MAV_RESULT_DENIED
            self.target = list(self.vehicle.position)
            self.setpoint = None
            self.taking_off = True
            return MAV.MAV_RESULT_ACCEPTED
        return self.set_mode("takeoff")

    def reposition(self, msg) -> int:
        """MAV_CMD_DO_REPOSITION (MAVSDK's goto_location): hold at a global position."""
        if msg.get_type() == "COMMAND_INT":
            lat, lon, alt = msg.x / 1e7, msg.y / 1e7, msg.z
        else:
            lat, lon, alt = msg.param5, msg.param6, msg.param7
        if not (self.armed and not self.landed):
            return MAV.MAV_RESULT_DENIED
        target = self.local(lat, lon, alt)
        if target is None or math.dist(target, self.vehicle.position) > 100.0:
            self.statustext("reposition refused: target not finite or over 100 m away")
            return MAV.MAV_RESULT_DENIED
        result = self.set_mode("loiter")
        if result == MAV.MAV_RESULT_ACCEPTED:
            self.target = list(target)
        return result

    def on_param_read(self, msg) -> None:
        names = list(self.params)
        pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        pid = pid.rstrip("\x00")
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                self.send_param(names[msg.param_index])
        elif pid in self.params:
            self.send_param(pid)

    def on_param_list(self, msg) -> None:
        for name in self.params:
            self.send_param(name)

    def on_param_set(self, msg) -> None:
        pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode(errors="replace")
        pid = pid.rstrip("\x00")
        p = self.params.get(pid)
        if p is None:
            self.statustext(f"parameter {pid} does not exist in the simulator")
            return
        value = decode_param(self.autopilot, msg.param_value, p.kind)
        if math.isfinite(value) and p.minimum <= value <= p.maximum:
            p.value = int(value) if p.kind == MAV.MAV_PARAM_TYPE_INT32 else float(value)
            self.counters.params_set += 1
            self.event(f"parameter {pid} = {p.value:g}")
        else:
            self.statustext(f"parameter {pid}: value {value} out of range")
        self.send_param(pid)  # the autopilot answers with the value now in force

    def on_timesync(self, msg) -> None:
        if msg.tc1 == 0:  # a request: answer with our time, echoing theirs
            self.link.send(self.link.mav.timesync_encode(time.monotonic_ns(), msg.ts1))

    # ---- the loop --------------------------------------------------------------------------
    def run(self) -> tuple[str, int]:
        """Serve until the duration, a signal or a crash; returns (status, exit code)."""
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
                    return f"stopped by {stopped[0]} at t = {self.vehicle.time:.2f} s", COMPLETED
                remaining = 0.0  # lockstep: no clock to keep
                if o.lockstep:
                    deadline = time.monotonic() + LOCKSTEP_IDLE
                    stepped = False
                    while not stepped and time.monotonic() < deadline and not stopped:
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
                next_wall, ended = self.fly_period(end, next_wall, remaining)
                if ended is not None:
                    return ended
            return f"completed: reached {end:g} s", COMPLETED
        finally:
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            if self.link.counters.bad_signature:
                self.event(f"{self.link.counters.bad_signature} frames refused for their signature "
                           "(unsigned, or signed with another key)")
            self.link.close()
            if self.mocap is not None:
                self.mocap.close()

