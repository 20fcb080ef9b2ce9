"""``slflc fly``: the SL-FLC position controller of the core flying a PX4 or ArduPilot vehicle
over MAVLink at 100 Hz, with the checks a flight needs.

Sequence: wait for the autopilot's heartbeat and a first estimate; on ArduPilot check that
GUID_OPTIONS makes SET_ATTITUDE_TARGET's thrust a thrust (bit 3) or refuse; stream neutral
set-points (level, hover thrust) and ask for OFFBOARD / GUIDED_NOGPS until the vehicle reports
it; then fly the scenario's trajectory, adapting and commanding only while the vehicle stays in
that mode. It ends by handing control back (hold) when the trajectory is done, on Ctrl-C or
SIGTERM, when the pilot changes mode, or by a failsafe: no fresh estimate for
`estimate_timeout` (hold or land, as configured) or leaving the geofence box (land).
"""

from __future__ import annotations

import math
import signal
import time
from dataclasses import dataclass, field

from slflc import _core, flight
from slflc.mavlink import frames, modes
from slflc.mavlink.flight_log import FlightLogWriter
from slflc.mavlink.link import MAV, Link
from slflc.scenario import Scenario

COMPANION_SYSTEM = 245
COMPANION_COMPONENT = MAV.MAV_COMP_ID_ONBOARD_COMPUTER


class FlightRefused(RuntimeError):
    """The runtime will not take control (a precondition failed); exit code 2."""


@dataclass
class RuntimeOptions:
    connection: str = "udpin:0.0.0.0:14540"
    law: str = "sl_flc"
    log_path: str = "flight.csv"
    clock: str = "wall"              # "wall": own 100 Hz timer; "vehicle": one cycle per estimate
    duration: float | None = None    # s of trajectory; default: the scenario's
    target_system: int = 1
    heartbeat_timeout: float = 10.0
    mode_timeout: float = 5.0
    stream_before_switch: float = 1.0
    quiet: bool = False
    mocap_connection: str | None = None  # a motion-capture stream on its own link
    mocap_velocity_tau: float = 0.03     # s, filter on differenced mocap positions


@dataclass
class Estimate:
    position: tuple | None = None
    velocity: tuple | None = None
    attitude: tuple | None = None    # roll, pitch, yaw (core)
    rates: tuple = (0.0, 0.0, 0.0)
    vehicle_time: float = math.nan
    received: float = -math.inf      # monotonic time of the last valid position
    rejected: int = 0


@dataclass
class FlightResult:
    status: str
    exit_code: int
    counters: dict = field(default_factory=dict)


class OffboardRuntime:
    def __init__(self, scenario: Scenario, options: RuntimeOptions):
        self.scenario = scenario
        self.options = options
        self.config = scenario.flight
        self.controller = flight.position_controller(scenario, options.law)
        self.mass = flight.model_mass(scenario)
        self.link = Link(options.connection, COMPANION_SYSTEM, COMPANION_COMPONENT,
                         peer_system=options.target_system)
        # with an external motion-capture stream, position, velocity and attitude come from it
        self.mocap = (Link(options.mocap_connection, COMPANION_SYSTEM, COMPANION_COMPONENT)
                      if options.mocap_connection else None)
        self._mocap_last = None  # (time s, position) of the last mocap sample
        self.estimate = Estimate()
        self.autopilot: int | None = None
        self.mode = "unknown"
        self.stop_reason: str | None = None
        self.guid_options: float | None = None
        self.log = FlightLogWriter(options.log_path)
        self.period = 1.0 / self.config.rate_hz
        self.events: list[str] = []

    # ---- input ------------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.events.append(text)
        if not self.options.quiet:
            print(text, flush=True)

    def receive(self, timeout: float = 0.0) -> bool:
        """Drain the links; returns True when a new valid position estimate arrived."""
        fresh = False
        if self.mocap is not None:
            fresh |= self.receive_mocap()
        for msg in self.link.poll(timeout):
            kind = msg.get_type()
            if kind == "HEARTBEAT":
                if msg.type in (MAV.MAV_TYPE_GCS, MAV.MAV_TYPE_ONBOARD_CONTROLLER):
                    continue
                self.autopilot = msg.autopilot
                self.mode = modes.mode_name(msg.autopilot, msg.custom_mode)
            elif self.mocap is not None and kind in ("LOCAL_POSITION_NED", "ODOMETRY"):
                continue  # the external stream is the estimate
            elif kind == "LOCAL_POSITION_NED":
                fresh |= self.accept(frames.ned_to_core((msg.x, msg.y, msg.z)),
                                     frames.ned_to_core((msg.vx, msg.vy, msg.vz)), msg.time_boot_ms)
            elif kind == "ODOMETRY":
                velocity = (msg.vx, msg.vy, msg.vz)
                if msg.child_frame_id == MAV.MAV_FRAME_BODY_FRD:
                    velocity = frames.rotate_body_to_ned(msg.q, velocity)
                fresh |= self.accept(frames.ned_to_core((msg.x, msg.y, msg.z)),
                                     frames.ned_to_core(velocity), msg.time_usec // 1000)
                self.take_attitude(msg.q, (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
            elif kind == "ATTITUDE_QUATERNION" and self.mocap is not None:
                self.take_rates((msg.rollspeed, msg.pitchspeed, msg.yawspeed))
            elif kind == "ATTITUDE_QUATERNION":
                self.take_attitude((msg.q1, msg.q2, msg.q3, msg.q4),
                                   (msg.rollspeed, msg.pitchspeed, msg.yawspeed))
            elif kind == "PARAM_VALUE":
                pid = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
                if pid.rstrip("\x00") == "GUID_OPTIONS":
                    self.guid_options = msg.param_value
        return fresh

    def receive_mocap(self) -> bool:
        """ODOMETRY (with velocity) or ATT_POS_MOCAP / VISION_POSITION_ESTIMATE (velocity from a
        filtered difference of positions) from the motion-capture link."""
        fresh = False
        for msg in self.mocap.poll(0.0):
            kind = msg.get_type()
            if kind == "ODOMETRY":
                velocity = (msg.vx, msg.vy, msg.vz)
                if msg.child_frame_id == MAV.MAV_FRAME_BODY_FRD:
                    velocity = frames.rotate_body_to_ned(msg.q, velocity)
                self.take_attitude(msg.q, None)
                fresh |= self.accept(frames.ned_to_core((msg.x, msg.y, msg.z)),
                                     frames.ned_to_core(velocity), msg.time_usec // 1000)
            elif kind in ("ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE"):
                if kind == "ATT_POS_MOCAP":
                    self.take_attitude(msg.q, None)
                else:
                    q = frames.quaternion_from_euler(msg.roll, msg.pitch, msg.yaw)
                    self.take_attitude(q, None)
                t = msg.time_usec / 1e6
                position = frames.ned_to_core((msg.x, msg.y, msg.z))
                velocity = self.differentiate(t, position)
                if velocity is not None:
                    fresh |= self.accept(position, velocity, msg.time_usec // 1000)
        return fresh

    def differentiate(self, t: float, position) -> tuple | None:
        """First-order low-passed backward difference of the mocap positions."""
        if not all(math.isfinite(v) for v in position):
            self.estimate.rejected += 1
            return None
        last = self._mocap_last
        self._mocap_last = (t, position, last[2] if last else (0.0, 0.0, 0.0))
        if last is None or t <= last[0]:
            return None if last is None else last[2]
        dt = t - last[0]
        raw = tuple((p - q) / dt for p, q in zip(position, last[1]))
        blend = 1.0 - math.exp(-dt / self.options.mocap_velocity_tau)
        velocity = tuple(v + blend * (r - v) for v, r in zip(last[2], raw))
        self._mocap_last = (t, position, velocity)
        return velocity

    def take_rates(self, rates) -> None:
        if all(math.isfinite(v) for v in rates):
            self.estimate.rates = frames.rates_frd_to_core(*rates)

    def take_attitude(self, q, rates) -> None:
        if all(math.isfinite(v) for v in q):
            self.estimate.attitude = frames.attitude_ned_to_core(*frames.euler_from_quaternion(q))
        if rates is not None:
            self.take_rates(rates)

    def accept(self, position, velocity, boot_ms) -> bool:
        """Reject NaN, Inf and implausible jumps; count them."""
        e = self.estimate
        values = tuple(position) + tuple(velocity)
        plausible = all(math.isfinite(v) for v in values)
        if plausible and math.sqrt(sum(v * v for v in velocity)) > self.config.max_speed:
            plausible = False
        if plausible and e.position is not None:
            gap = max(self.period, time.monotonic() - e.received)
            jump = math.dist(position, e.position)
            plausible = jump <= self.config.max_speed * gap + 0.5
        if not plausible:
            e.rejected += 1
            return False
        e.position, e.velocity = tuple(position), tuple(velocity)
        e.vehicle_time = boot_ms / 1000.0
        e.received = time.monotonic()
        return True

    def estimate_age(self) -> float:
        return time.monotonic() - self.estimate.received

    # ---- output -----------------------------------------------------------------------------
    def send_heartbeat(self) -> None:
        self.link.send(self.link.mav.heartbeat_encode(
            MAV.MAV_TYPE_ONBOARD_CONTROLLER, MAV.MAV_AUTOPILOT_INVALID, 0, 0, MAV.MAV_STATE_ACTIVE))

    def send_setpoint(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        q = frames.quaternion_from_euler(*frames.attitude_core_to_ned(roll, pitch, yaw))
        boot_ms = int(time.monotonic() * 1000) & 0xFFFFFFFF
        # type_mask 7: ignore the body rates; attitude and thrust are used
        self.link.send(self.link.mav.set_attitude_target_encode(
            boot_ms, self.options.target_system, 1, 7, q, 0.0, 0.0, 0.0, thrust))

    def request_mode(self, name: str) -> None:
        self.link.send(modes.set_mode_command(self.link.mav, self.options.target_system,
                                              self.autopilot, name))

    def hand_back(self, reason: str, mode: str) -> None:
        """Stop commanding and ask the autopilot to take over (hold or land)."""
        self.say(f"{reason}: asking the autopilot to {mode}")
        target = {"hold": "loiter", "land": "land"}[mode]
        for _ in range(3):
            self.request_mode(target)
        self.log.write({"wall_time": time.time(), "phase": f"handback_{mode}", "mode": self.mode,
                        "estimate_age": self.estimate_age()})

    # ---- the flight -------------------------------------------------------------------------
    def on_signal(self, signum, frame) -> None:
        self.stop_reason = f"interrupted by {signal.Signals(signum).name}"

    def connect(self) -> None:
        deadline = time.monotonic() + self.options.heartbeat_timeout
        self.say(f"waiting for a heartbeat on {self.options.connection}")
        while self.autopilot is None or self.estimate.position is None or self.estimate.attitude is None:
            if time.monotonic() > deadline:
                raise FlightRefused(
                    "connection: no autopilot heartbeat with a position and attitude estimate within "
                    f"{self.options.heartbeat_timeout:g} s")
            self.receive(0.05)
            self.send_heartbeat()
        name = "PX4" if self.autopilot == modes.PX4 else "ArduPilot"
        self.say(f"connected to {name} (system {self.options.target_system}), mode {self.mode}")
        if self.autopilot == modes.ARDUPILOT:
            self.check_ardupilot_thrust_option()

    def check_ardupilot_thrust_option(self) -> None:
        deadline = time.monotonic() + 3.0
        while self.guid_options is None and time.monotonic() < deadline:
            self.link.send(self.link.mav.param_request_read_encode(
                self.options.target_system, 1, b"GUID_OPTIONS", -1))
            self.receive(0.3)
        if self.guid_options is None:
            raise FlightRefused("GUID_OPTIONS: no answer from the autopilot; cannot confirm that "
                                "SET_ATTITUDE_TARGET's thrust is a thrust")
        if not int(self.guid_options) & modes.ARDUPILOT_THRUST_OPTION:
            raise FlightRefused(
                f"GUID_OPTIONS: is {int(self.guid_options)}, bit 3 (value 8) must be set so that "
                "ArduPilot reads the thrust field as thrust, not as a climb rate")

    def wait_cycle(self, next_cycle: float) -> bool:
        """Wait for the next cycle; returns True when a fresh estimate arrived meanwhile."""
        fresh = False
        if self.options.clock == "vehicle":
            deadline = time.monotonic() + self.config.estimate_timeout
            while not fresh and time.monotonic() < deadline and self.stop_reason is None:
                fresh = self.receive(max(0.0, deadline - time.monotonic()))
            return fresh
        while True:
            remaining = next_cycle - time.monotonic()
            fresh |= self.receive(max(0.0, remaining))
            if remaining <= 0:
                return fresh

    def run(self) -> FlightResult:
        previous = {s: signal.signal(s, self.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self.connect()
            return self.fly()
        except FlightRefused as exc:
            self.say(f"refused: {exc}")
            return FlightResult(f"refused: {exc}", 2)
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self.log.close()
            self.link.close()
            if self.mocap is not None:
                self.mocap.close()

    def fly(self) -> FlightResult:
        cfg = self.config
        offboard = modes.offboard_mode(self.autopilot)
        duration = self.options.duration or self.scenario.duration
        offset = (0.0, 0.0, 0.0)
        reference = None
        phase = "streaming"
        stream_start = None
        last_request = -math.inf
        t0_vehicle = t0_wall = None
        last_cycle = None
        overruns = 0
        last_heartbeat = -math.inf
        status, code = "completed", 0
        next_cycle = time.monotonic()
        hover = cfg.hover_thrust

        first = True
        while True:
            next_cycle += self.period
            if not first:
                self.wait_cycle(next_cycle)
            first = False
            started = time.monotonic()
            if started - last_heartbeat >= 1.0:
                self.send_heartbeat()
                last_heartbeat = started
            period = started - last_cycle if last_cycle is not None else self.period
            last_cycle = started
            jitter = period - self.period
            if jitter > 0.5 * self.period:
                overruns += 1
            age = self.estimate_age()
            e = self.estimate

            if self.stop_reason is not None:
                self.hand_back(self.stop_reason, "hold")
                status, code = self.stop_reason, 0
                break
            if age > cfg.estimate_timeout:
                self.hand_back(f"failsafe: no fresh estimate for {age:.3f} s", cfg.failsafe)
                status, code = f"failsafe: estimate lost for {age:.3f} s", 1
                break
            if not all(lo <= p <= hi for p, lo, hi in zip(e.position, cfg.geofence_min, cfg.geofence_max)):
                self.hand_back("failsafe: left the geofence", "land")
                status, code = "failsafe: left the geofence", 1
                break

            row = {"wall_time": time.time(), "mode": self.mode, "phase": phase,
                   "estimate_age": age, "rejected": e.rejected + self.controller.rejected,
                   "loop_period": period, "loop_jitter": jitter, "overruns": overruns}
            row.update(zip(("x", "y", "z"), e.position))
            row.update(zip(("vx", "vy", "vz"), e.velocity))
            row.update(zip(("roll", "pitch", "yaw"), e.attitude))

            if phase == "streaming":
                # neutral set-points: level at the current heading, hover thrust; nothing adapts
                self.send_setpoint(0.0, 0.0, e.attitude[2], hover)
                clock = e.vehicle_time if self.options.clock == "vehicle" else started
                stream_start = clock if stream_start is None else stream_start
                if self.mode == offboard:
                    phase = "offboard"
                    if cfg.anchor == "current":
                        start = flight.trajectory_params(self.scenario).center
                        offset = tuple(p - c for p, c in zip(e.position, start))
                    reference = flight.reference_generator(self.scenario, offset)
                    t0_vehicle, t0_wall = e.vehicle_time, started
                    self.say(f"{offboard}: flying {self.scenario.name} with {self.options.law} "
                             f"for {duration:g} s")
                elif clock - stream_start > self.options.stream_before_switch:
                    if clock - stream_start > self.options.stream_before_switch + self.options.mode_timeout:
                        status, code = f"refused: the vehicle did not enter {offboard}", 2
                        self.say(status)
                        break
                    if clock - last_request > 0.5:
                        self.request_mode(offboard)
                        last_request = clock
                row["time"] = 0.0
                self.log.write(row)
                continue

            if self.mode != offboard:
                status, code = f"pilot took control: mode is {self.mode}", 0
                self.say(status + "; stopped commanding")
                break
            t = (e.vehicle_time - t0_vehicle) if self.options.clock == "vehicle" else started - t0_wall
            if t >= duration:
                self.hand_back("trajectory complete", "hold")
                break
            ref = reference.update(t, self.period)
            estimate = self._core_estimate()
            command = self.controller.update(estimate, ref, period if self.options.clock == "wall" else self.period)
            thrust = frames.normalised_thrust(command.thrust, self.mass, flight.GRAVITY, hover)
            self.send_setpoint(command.roll, command.pitch, command.yaw, thrust)
            row.update(time=t, roll_cmd=command.roll, pitch_cmd=command.pitch, yaw_cmd=command.yaw,
                       thrust_cmd=command.thrust, thrust_normalised=thrust,
                       compute_time=time.monotonic() - started)
            row.update(zip(("x_ref", "y_ref", "z_ref"), ref.position))
            row.update(zip(("vx_ref", "vy_ref", "vz_ref"), ref.velocity))
            row.update(zip(flight.GAIN_NAMES, self.controller.gains))
            row.update(zip(flight.DISTURBANCE_NAMES, self.controller.disturbance_estimates))
            self.log.write(row)

        counters = {"rejected_estimates": self.estimate.rejected,
                    "controller_rejections": self.controller.rejected,
                    **{f"link_{k}": v for k, v in vars(self.link.counters).items()}}
        self.say(f"{status}; log: {self.options.log_path}")
        self.say("counters: " + ", ".join(f"{k} {v}" for k, v in counters.items()))
        return FlightResult(status, code, counters=counters)

    def _core_estimate(self):
        e = self.estimate
        est = _core.VehicleEstimate()
        est.position, est.velocity, est.rates = e.position, e.velocity, e.rates
        est.roll, est.pitch, est.yaw = e.attitude
        return est
