"""The simulated vehicle as an autopilot flies it, whatever carries its messages (MAVLink in
:mod:`slflc.vehicle.sitl`, PX4's ROS 2 topics in :mod:`slflc.vehicle.ros2.sitl`): the core's
plant, the autopilot's modes and arming, its own position control (hold, land, take off, return,
missions, position set-points, by the core's FLC), offboard set-points and their loss, the
parameters that change what it does.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from slflc import _core
from slflc.sim import flight
from slflc.sim.status import COMPLETED, flight_exit_code
from slflc.scenario import checks
from slflc.scenario import configuration
from slflc.core.errors import InputError
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.link import MAV
from slflc.vehicle.mission import MISSION_MODE, MissionServer, item_goal
from slflc.scenario.schema import Scenario

LOCKSTEP_IDLE = 0.05   # s of wall time after which a silent lockstep simulation steps on its own
REST_HEIGHT = 0.06     # m: the centre of mass above the ground, standing on the landing gear
TAKEOFF_SPEED = 1.0    # m/s
CRUISE_SPEED = 2.0     # m/s horizontally, to a hold target (return, reposition, position set-point)
CRUISE_ACCELERATION = 1.5  # m/s^2 horizontally (PX4 MPC_ACC_HOR 3, ArduCopter WPNAV_ACCEL 2.5: gentler, for the FLC hold)
CLIMB_SPEED = 1.5      # m/s vertically at most (above either autopilot's landing speed)
CLIMB_ACCELERATION = 0.7   # m/s^2 vertically: a climb beside a horizontal move stays within the tilt limit
CRASH_SPEED = 3.5      # m/s: a touchdown faster than the fastest landing either autopilot allows
SETPOINT_STREAM = 0.5  # s: offboard needs a set-point at least this recent (PX4: > 2 Hz)
FORCED_DISARM = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2 that disarms in the air
ORIGIN = (47.397742, 8.545594, 488.0)  # lat, lon (deg), altitude AMSL (m) of the local origin
EARTH_RADIUS = 6378137.0
BATTERY_CAPACITY_MAH = 5000.0
BATTERY_CELLS = 4


@dataclass
class SitlOptions:
    connection: str = "udpout:127.0.0.1:14540"
    autopilot: str = "px4"            # or "ardupilot"
    lockstep: bool = False
    speed: float = 1.0                # simulated seconds per wall second (real-time clock)
    estimate_rate: float = 100.0      # Hz of LOCAL_POSITION_NED / ATTITUDE_QUATERNION
    hover_thrust: float | None = None  # None: the scenario's [flight] hover_thrust
    offboard_timeout: float = 1.0     # s (PX4 COM_OF_LOSS_T)
    guid_options: int = 8             # ArduPilot GUID_OPTIONS
    duration: float | None = None     # stop after this much simulated time
    system_id: int = 1
    on_ground: bool = False           # start standing, disarmed, instead of hovering
    mocap_connection: str | None = None  # also stream ATT_POS_MOCAP here, as a mocap bridge would
    signing_key: bytes | None = None


@dataclass
class Parameter:
    value: float
    kind: int       # MAV_PARAM_TYPE
    minimum: float  # a PARAM_SET outside [minimum, maximum] is refused
    maximum: float


def parameter_table(autopilot: int, options: SitlOptions, hover: float) -> dict[str, Parameter]:
    """The parameters each flavour serves: value, type and range, declared once."""
    real, int32 = MAV.MAV_PARAM_TYPE_REAL32, MAV.MAV_PARAM_TYPE_INT32
    if autopilot == modes.PX4:
        return {"MPC_THR_HOVER": Parameter(hover, real, 0.1, 0.8),
                "COM_OF_LOSS_T": Parameter(options.offboard_timeout, real, 0.0, 60.0),
                "COM_OBL_RC_ACT": Parameter(0, int32, 0, 7),  # 0 position, 3 return, 4 land, 5 hold
                "MIS_TAKEOFF_ALT": Parameter(2.5, real, 0.5, 100.0),  # m
                "MPC_LAND_SPEED": Parameter(0.7, real, 0.2, 3.0)}     # m/s
    return {"GUID_OPTIONS": Parameter(options.guid_options, int32, 0, 2**16 - 1),
            "MOT_THST_HOVER": Parameter(hover, real, 0.125, 0.6875),
            "PILOT_TKOFF_ALT": Parameter(250.0, real, 0.0, 1000.0),  # cm (ArduCopter's 0 = 1 m)
            "LAND_SPEED": Parameter(50, int32, 30, 200)}             # cm/s


# PX4 COM_OBL_RC_ACT: what offboard loss switches to (the simulator has no RC, so the manual
# choices hold position, and termination or disarm land).
PX4_OFFBOARD_LOSS = {0: "posctl", 1: "altctl", 2: "posctl", 3: "rtl", 4: "land", 5: "loiter",
                     6: "land", 7: "land"}
# The modes the simulator flies, by what it does in them.
HOLD_MODES = {"posctl", "altctl", "loiter", "ready", "poshold", "alt_hold", "brake"}
RTL_MODES = {"rtl", "smart_rtl", "auto_rtl"}
SETPOINT_MODES = {modes.PX4: {"offboard"}, modes.ARDUPILOT: {"guided", "guided_nogps"}}
FLYABLE = {modes.PX4: {"posctl", "altctl", "loiter", "ready", "takeoff", "land", "rtl", "offboard",
                       "mission"},
           modes.ARDUPILOT: {"guided", "guided_nogps", "loiter", "poshold", "alt_hold", "brake",
                             "land", "rtl", "smart_rtl", "auto_rtl", "auto"}}


def approach_params() -> _core.TargetApproachParams:
    p = _core.TargetApproachParams()
    p.horizontal_speed, p.horizontal_acceleration = CRUISE_SPEED, CRUISE_ACCELERATION
    p.vertical_speed, p.vertical_acceleration = CLIMB_SPEED, CLIMB_ACCELERATION
    return p



@dataclass
class Counters:
    setpoints: int = 0
    rejected_setpoints: int = 0
    position_setpoints: int = 0
    commands: int = 0
    unsupported_commands: int = 0
    params_set: int = 0
    bad_messages: int = 0


@dataclass
class Setpoint:
    """The latest offboard set-point: an attitude (with thrust) or a position target."""
    kind: str                                   # "attitude" or "position"
    received_sim: float
    received_wall: float
    command: object = None                      # core AttitudeThrustCommand (attitude)
    rates: tuple | None = None                  # body rates to integrate (rate mode)
    position: list = field(default_factory=lambda: [math.nan] * 3)   # core frame, NaN = unset
    velocity: list = field(default_factory=lambda: [math.nan] * 3)
    acceleration: list = field(default_factory=lambda: [0.0] * 3)
    yaw: float = math.nan



class SimulatedFlight:
    """The vehicle and the autopilot's logic; a transport subclass reads set-points and commands
    into it, calls :meth:`advance` once a period and publishes what it shows."""

    def __init__(self, scenario: Scenario, options: SitlOptions):
        self.scenario = scenario
        self.options = options
        self.autopilot = modes.PX4 if options.autopilot == "px4" else modes.ARDUPILOT
        try:
            self.vehicle = _core.SimulatedVehicle(configuration.flight_config(scenario, "flc"))
        except ValueError as exc:
            raise InputError(f"{scenario.name}: {exc}") from None
        # the autopilot's own position control (hold, land, takeoff, return, position set-points)
        self.hold_controller = checks.position_controller(scenario, "flc")
        hover = options.hover_thrust if options.hover_thrust is not None else scenario.flight.hover_thrust
        self.params = parameter_table(self.autopilot, options, hover)
        name = "MPC_THR_HOVER" if self.autopilot == modes.PX4 else "MOT_THST_HOVER"
        p = self.params[name]
        if not p.minimum <= hover <= p.maximum:
            raise InputError(f"hover thrust: {hover:g} is outside {name}'s range "
                             f"[{p.minimum:g}, {p.maximum:g}]")
        self.mass = configuration.model_mass(scenario)
        self.period = 1.0 / options.estimate_rate
        self.counters = Counters()
        self.events: list[str] = []
        x, y, z = self.vehicle.position
        self.home = (x, y, 0.0)
        self.landed = options.on_ground
        self.armed = not options.on_ground
        if self.landed:
            self.vehicle.place_at_rest(x, y, REST_HEIGHT)
        self.mode = "posctl" if self.autopilot == modes.PX4 else "loiter"
        self.target = list(self.vehicle.position)  # what hold, land, takeoff and rtl fly to
        self.approach = _core.TargetApproach(approach_params())  # the way there
        self.mission = MissionServer(None, self.autopilot, self.event)  # its link: the transport's
        self.reached_at: float | None = None  # when the current mission item's goal was reached
        self.approach.reset(self.vehicle.position, self.vehicle.velocity)
        self.setpoint: Setpoint | None = None
        self.consumed_mah = 0.0
        self.crashed: str | None = None
        self.taking_off = False  # ArduCopter's takeoff in GUIDED

    # ---- parameters ----------------------------------------------------------------------
    @property
    def hover_thrust(self) -> float:
        return self.params["MPC_THR_HOVER" if self.autopilot == modes.PX4 else "MOT_THST_HOVER"].value

    def takeoff_altitude(self) -> float:
        if self.autopilot == modes.PX4:
            return self.params["MIS_TAKEOFF_ALT"].value
        return max(1.0, self.params["PILOT_TKOFF_ALT"].value / 100.0)

    def land_speed(self) -> float:
        if self.autopilot == modes.PX4:
            return self.params["MPC_LAND_SPEED"].value
        return self.params["LAND_SPEED"].value / 100.0

    def offboard_timeout(self) -> float:
        return self.params["COM_OF_LOSS_T"].value if self.autopilot == modes.PX4 else 1.0

    # ---- modes and arming ------------------------------------------------------------------
    def event(self, text: str) -> None:
        self.events.append(f"t={self.vehicle.time:.2f} {text}")

    def set_mode(self, name: str) -> int:
        """Switch mode; returns the MAV_RESULT."""
        if name not in FLYABLE[self.autopilot]:
            self.statustext(f"mode {name} is not available in the simulator")
            return MAV.MAV_RESULT_DENIED
        if name == "offboard" and not self.setpoint_fresh(SETPOINT_STREAM):
            self.statustext("offboard refused: no set-point stream")
            return MAV.MAV_RESULT_DENIED  # PX4 refuses offboard unless set-points already stream
        if name == "takeoff" and not (self.armed and self.landed):
            return MAV.MAV_RESULT_DENIED
        if name == MISSION_MODE[self.autopilot]:
            if not self.mission.flyable():
                self.statustext("mission refused: no mission stored")
                return MAV.MAV_RESULT_DENIED
            if name != self.mode:
                self.mission.restart_if_finished()
                self.reached_at = None
        x, y, z = self.vehicle.position
        if name in HOLD_MODES or name in SETPOINT_MODES[self.autopilot]:
            self.target = [x, y, z]
        elif name == "takeoff":
            self.target = [x, y, z]  # the climb ramps the altitude up from here
        elif name in RTL_MODES:
            self.target = [self.home[0], self.home[1], max(z, self.home[2] + 1.0)]
        if name != self.mode:
            self.taking_off = False
            self.approach.reset(self.vehicle.position, self.vehicle.velocity)
            self.event(f"mode {self.mode} -> {name}")
            self.announce_mode()
        self.mode = name
        return MAV.MAV_RESULT_ACCEPTED

    def arm(self, arm: bool, force: bool) -> int:
        if arm == self.armed:
            return MAV.MAV_RESULT_ACCEPTED
        if arm:
            self.armed = True
            self.event("armed")
            return MAV.MAV_RESULT_ACCEPTED
        if not self.landed and not force:
            self.statustext("disarming refused: the vehicle is flying")
            return MAV.MAV_RESULT_DENIED
        self.armed = False
        self.event("disarmed" + ("" if self.landed else " in the air (forced)"))
        return MAV.MAV_RESULT_ACCEPTED

    def setpoint_fresh(self, age: float) -> bool:
        sp = self.setpoint
        return sp is not None and time.monotonic() - sp.received_wall <= age / max(self.options.speed, 1e-9)

    # ---- what the vehicle does -------------------------------------------------------------
    def command(self):
        """The attitude-and-thrust command the autopilot flies this period."""
        t = self.vehicle.time
        sp = self.setpoint
        if self.mode in SETPOINT_MODES[self.autopilot] and sp is not None:
            if t - sp.received_sim > self.offboard_timeout():
                self.setpoint = None
                loss = (PX4_OFFBOARD_LOSS.get(int(self.params["COM_OBL_RC_ACT"].value), "posctl")
                        if self.autopilot == modes.PX4 else "loiter")
                self.event(f"offboard set-points lost for {self.offboard_timeout():g} s")
                self.set_mode(loss)
            elif sp.kind == "attitude":
                return self.attitude_command(sp)
            elif self.mode != "guided_nogps":
                return self.position_command(sp)
        return self.mode_command()

    def attitude_command(self, sp: Setpoint):
        if sp.rates is not None:  # rate mode: the attitude target follows the body rates
            c = sp.command
            c.roll += sp.rates[0] * self.period
            c.pitch += sp.rates[1] * self.period
            c.yaw += sp.rates[2] * self.period
            limit = math.radians(60.0)
            c.roll, c.pitch = max(-limit, min(limit, c.roll)), max(-limit, min(limit, c.pitch))
        return sp.command

    def position_command(self, sp: Setpoint):
        """PX4 offboard position / velocity / acceleration control, by the core's FLC: a position
        alone is approached at the cruise speed and acceleration; with a velocity the set-point
        is followed as it is."""
        e = self.vehicle.estimate()
        if all(math.isfinite(v) for v in sp.position) and not any(math.isfinite(v) for v in sp.velocity):
            self.target = list(sp.position)
            reference = self.approach.update(tuple(sp.position), self.period)
            reference.acceleration = tuple(a + (f if math.isfinite(f) else 0.0)
                                           for a, f in zip(reference.acceleration, sp.acceleration))
            reference.yaw = sp.yaw if math.isfinite(sp.yaw) else e.yaw
            return self.hold_controller.update(e, reference, self.period)
        self.approach.reset(self.vehicle.position, self.vehicle.velocity)
        reference = _core.PositionReference()
        position = list(self.target)
        velocity = [0.0, 0.0, 0.0]
        for i in range(3):
            if math.isfinite(sp.position[i]):
                position[i] = sp.position[i]
            elif math.isfinite(sp.velocity[i]):
                position[i] = self.target[i] + sp.velocity[i] * self.period
            if math.isfinite(sp.velocity[i]):
                velocity[i] = sp.velocity[i]
        self.target = position
        reference.position = tuple(position)
        reference.velocity = tuple(velocity)
        reference.acceleration = tuple(sp.acceleration)
        reference.yaw = sp.yaw if math.isfinite(sp.yaw) else e.yaw
        return self.hold_controller.update(e, reference, self.period)

    def mode_command(self):
        """Hold, land, take off, return or fly the mission with the core's FLC."""
        e = self.vehicle.estimate()
        if self.mode == MISSION_MODE[self.autopilot]:
            self.fly_mission(e.position)
        x, y, z = self.target
        if self.mode == "land" or (self.mode in RTL_MODES and math.dist(e.position[:2], (x, y)) < 0.3):
            if self.mode != "land":
                self.set_mode("land")
            vz = -self.land_speed()
            z = self.target[2] = max(self.home[2] - 1.0, self.target[2] + vz * self.period)
        elif self.mode == "takeoff" or self.taking_off:
            goal = self.home[2] + self.takeoff_altitude()
            if e.position[2] > goal - 0.1:
                self.taking_off = False
                if self.mode == "takeoff":  # PX4 loiters where its takeoff ends
                    self.set_mode("loiter")
            else:
                vz = TAKEOFF_SPEED
                z = self.target[2] = min(goal, self.target[2] + vz * self.period)
        # the target (home, a reposition, the climb or descent) is approached at the cruise
        # speed and acceleration, not by one saturated step; RTL flies at the current altitude
        reference = self.approach.update((x, y, z), self.period)
        reference.yaw = e.yaw
        return self.hold_controller.update(e, reference, self.period)

    def fly_mission(self, here) -> None:
        """Set the target for the current mission item; go on to the next once it is done. A
        return or a landing hands over to that mode (PX4 reports no item reached for it)."""
        m = self.mission
        for _ in range(len(m.items) + 1):  # items that move nothing are done at once
            item = m.current_item()
            if item is None:  # finished: hold where the last item ended
                return
            goal = item_goal(item, self.local, ORIGIN[2] + self.home[2], tuple(here))
            if goal.kind == "skip":
                m.advance()
                continue
            if goal.kind in ("rtl", "land"):
                m.advance()
                self.set_mode(goal.kind)
                return
            self.target = list(goal.position)
            if goal.kind == "takeoff":
                done = here[2] >= goal.position[2] - 0.3
            else:
                # reached once the set-point has stopped at the waypoint and the vehicle is
                # within the acceptance radius (a waypoint that is not flown through)
                arrived = not any(self.approach.velocity)
                if (self.reached_at is None and arrived
                        and math.dist(here, goal.position) <= goal.acceptance):
                    self.reached_at = self.vehicle.time
                done = self.reached_at is not None and self.vehicle.time - self.reached_at >= goal.hold
            if not done:
                return
            self.reached_at = None
            m.advance()

    def fly_period(self, end: float, next_wall: float, remaining: float):
        """The end of one real-time period, as both transports run it: resync a clock that fell
        far behind (the process was stopped), advance the vehicle, publish what it now shows.
        Returns the next period's wall time and, once the run ends, its (status, exit code)."""
        if -remaining > 0.5:
            next_wall = time.monotonic()
        if not self.advance():
            self.publish()
            return next_wall, (self.crashed, flight_exit_code(self.crashed))
        self.publish()
        if self.vehicle.time >= end:
            return next_wall, (f"completed: reached {end:g} s", COMPLETED)
        return next_wall, None

    def advance(self) -> bool:
        """One period of the vehicle; False once it crashed."""
        command = self.command()
        if not self.armed:
            command = _core.AttitudeThrustCommand(0.0, 0.0, self.vehicle.attitude[2], 0.0)
        # on the gear until the thrust clearly exceeds the weight (a climb from rest at the
        # approach's 0.7 m/s^2 asks for 1.07 m g)
        standing = self.landed and not (self.armed and command.thrust > 1.03 * self.mass * flight.GRAVITY)
        if self.landed and not standing:
            self.landed = False
            self.event("took off")
        if not self.vehicle.advance(command, self.period):
            self.crashed = self.vehicle.exit_status
            return False
        x, y, z = self.vehicle.position
        if standing:  # on the gear: the physics runs, the ground holds the vehicle
            self.vehicle.place_at_rest(x, y, REST_HEIGHT)
            self.hold_controller.reset()
            self.approach.reset(self.vehicle.position, (0.0, 0.0, 0.0))
        elif z < REST_HEIGHT and self.vehicle.velocity[2] <= 0.0:  # touched down
            if -self.vehicle.velocity[2] > CRASH_SPEED:  # fell: a crash, not a landing
                self.crashed = (f"crashed: hit the ground at {-self.vehicle.velocity[2]:.1f} m/s "
                                f"at t = {self.vehicle.time:.2f} s")
                return False
            self.landed = True
            self.vehicle.place_at_rest(x, y, REST_HEIGHT)
            self.event("landed")
            if self.mode == "land" or not self.armed:
                self.armed = False
                self.event("disarmed after landing")
        self.drain_battery(self.period)
        return True

    def drain_battery(self, dt: float) -> None:
        current = 20.0 if not self.landed else 0.5  # A
        self.consumed_mah += current * dt / 3.6

    def local(self, lat: float, lon: float, alt: float) -> tuple | None:
        """The core-frame position of a latitude, longitude (deg) and altitude AMSL (m); an
        unset (NaN) altitude keeps the current one."""
        if not (math.isfinite(lat) and math.isfinite(lon)):
            return None
        north = math.radians(lat - ORIGIN[0]) * EARTH_RADIUS
        east = math.radians(lon - ORIGIN[1]) * EARTH_RADIUS * math.cos(math.radians(ORIGIN[0]))
        up = alt - ORIGIN[2] if math.isfinite(alt) else self.vehicle.position[2]
        return frames.ned_to_core((north, east, -up))


    # ---- what a transport refines ------------------------------------------------------------
    def statustext(self, text: str, severity: int = MAV.MAV_SEVERITY_WARNING) -> None:
        """Tell the user (the transport also sends it); here, an event."""
        self.events.append(f"t={self.vehicle.time:.2f} {text}")

    def announce_mode(self) -> None:
        """A new mode: the transport says so at once."""
