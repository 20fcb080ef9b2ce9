"""``slflc fly``: the position controller of the core flying a PX4 or ArduPilot vehicle over
MAVLink, on a fixed-rate loop, with the checks a flight needs.

The loop runs on a monotonic deadline schedule at the scenario's rate. Between deadlines it reads
the links within a per-cycle budget of datagrams and time, so that no input rate can starve it; a
deadline that has already passed is skipped and counted, never replayed. Each cycle asks the
:class:`~slflc.vehicle.supervisor.FlightSupervisor` what to do and does it.

The commands do not depend on the host's timing. Every accepted estimate is kept, as the core
sees it (with the attitude and rates known when its position arrived), and the core is stepped
once per estimate, in order, with ``dt`` the spacing of the estimates' own timestamps (bounded to
[period / 4, estimate_timeout]). The reference, its set-point filter and the controller all
advance on that clock: the trajectory's time is the sum of those ``dt``, never the wall clock. A
late cycle steps the core over the estimates that arrived meanwhile and sends the last command;
it may delay a command, never change it. A cycle without a fresh estimate sends the last set-point
again (counted as held). The flight's samples begin with the first estimate that arrives after
the autopilot reported its current mode.
"""

from __future__ import annotations

import math
import signal
import time
from collections import deque
from dataclasses import dataclass, field

from slflc import _core
from slflc.core import estimates
from slflc.sim import flight
from slflc.scenario import checks
from slflc.scenario import configuration
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.flight_log import FlightLogWriter
from slflc.vehicle.link import MAV, Link
from slflc.vehicle.supervisor import (Action, Decision, FlightSupervisor, Phase, SupervisorConfig,
                                      SupervisorInputs)
from slflc.scenario.schema import Scenario

COMPANION_SYSTEM = 245
COMPANION_COMPONENT = MAV.MAV_COMP_ID_ONBOARD_COMPUTER
READ_DATAGRAMS_PER_CYCLE = 1024  # datagrams read from a link between two deadlines at most
READ_TIME_FRACTION = 0.5         # of the period spent reading at most
READ_CHUNK = 16                  # datagrams per poll, between two looks at the budget
AUTOPILOT_ESTIMATES = ("LOCAL_POSITION_NED", "ODOMETRY")   # what the autopilot's link may give
MOCAP_ESTIMATES = ("ODOMETRY", "ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE")  # the mocap link's
PENDING_ESTIMATES = 64           # estimates kept for the core between two cycles at most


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


PRIORITY_NICE = -10       # "high": ahead of the ordinary processes of a busy companion computer
PRIORITY_FIFO = 10        # "realtime": a SCHED_FIFO priority below the kernel's own threads


def raise_priority(priority: str) -> str:
    """Raise this process's scheduling priority; returns what it now runs at, in words. Without
    the right (root or CAP_SYS_NICE) it stays as it was, and says so."""
    import os

    try:
        if priority == "realtime":
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY_FIFO))
            return f"real-time priority (SCHED_FIFO {PRIORITY_FIFO})"
        if priority == "high":
            os.setpriority(os.PRIO_PROCESS, 0, min(os.getpriority(os.PRIO_PROCESS, 0), PRIORITY_NICE))
            return f"high priority (nice {os.getpriority(os.PRIO_PROCESS, 0)})"
    except (PermissionError, AttributeError, OSError) as exc:
        return f"normal priority ({priority} refused: {getattr(exc, 'strerror', None) or exc}; needs root or CAP_SYS_NICE)"
    return "normal priority"


@dataclass(frozen=True)
class EstimateSample:
    """One accepted estimate as the core steps on it: its position and velocity, and the attitude
    and body rates known when it arrived."""
    position: tuple
    velocity: tuple
    attitude: tuple
    rates: tuple
    stamp: float                     # s, the estimate's own timestamp


@dataclass
class Estimate:
    position: tuple | None = None
    velocity: tuple | None = None
    attitude: tuple | None = None    # roll, pitch, yaw (core)
    rates: tuple = (0.0, 0.0, 0.0)
    stamp: float = math.nan          # s, the estimate's own timestamp
    received: float = -math.inf      # monotonic time of the last valid position
    rejected: int = 0


@dataclass
class LoopCounters:
    cycles: int = 0
    skipped: int = 0        # deadlines missed entirely (not replayed)
    overruns: int = 0       # cycles that started more than half a period late
    held: int = 0           # controlled cycles without a fresh estimate (last set-point resent)
    dropped: int = 0        # estimates that arrived beyond PENDING_ESTIMATES in one cycle
    caught_up: int = 0      # cycles that stepped the core over more than one estimate
    read_budget_hits: int = 0  # cycles whose reading stopped at the budget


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
        self.controller = checks.position_controller(scenario, options.law)
        self.mass = configuration.model_mass(scenario)
        self.period = 1.0 / self.config.rate_hz
        self.log = FlightLogWriter(options.log_path)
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
        self._mocap_time = None  # of the last mocap sample (s)
        self._mocap_velocity = _core.FilteredDifference3()  # the core's filter, started at rest
        self._mocap_velocity.seed((0.0, 0.0, 0.0))
        self.estimate = Estimate()
        self.pending: deque[EstimateSample] = deque()  # accepted, not yet stepped on
        self.autopilot: int | None = None
        self.mode = "unknown"
        self.mode_denied = False
        self.last_autopilot_message = -math.inf
        self.guid_options: float | None = None
        self.signal: str | None = None
        self.loop = LoopCounters()
        self.supervisor = FlightSupervisor(SupervisorConfig(
            connect_timeout=options.heartbeat_timeout,
            stream_before_switch=options.stream_before_switch, mode_timeout=options.mode_timeout,
            estimate_timeout=self.config.estimate_timeout, link_timeout=options.link_timeout,
            failsafe=self.config.failsafe, geofence_min=tuple(self.config.geofence_min),
            geofence_max=tuple(self.config.geofence_max)))
        self.events: list[str] = []
        self._last_heartbeat = -math.inf
        self._last_param_request = -math.inf
        self._param_wait_since: float | None = None

    # ---- input ------------------------------------------------------------------------------
    def say(self, text: str) -> None:
        self.events.append(text)
        if not self.options.quiet:
            print(text, flush=True)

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
                self.autopilot = msg.autopilot
                mode = modes.mode_name(msg.autopilot, msg.custom_mode)
                if mode != self.mode:  # what arrived before is of the previous mode
                    self.pending.clear()
                self.mode = mode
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

    def take_estimate(self, m: frames.EstimateMessage, rates: bool) -> None:
        """Attitude (and, with ``rates``, body rates) first, then position and velocity; a message
        without velocity gets the filtered difference of its positions."""
        if m.quaternion is not None:
            self.take_attitude(m.quaternion, m.rates if rates else None)
        velocity = m.velocity if m.velocity is not None else self.differentiate(m.stamp, m.position)
        if velocity is not None:
            self.accept(m.position, velocity, m.stamp)

    def differentiate(self, t: float, position) -> tuple | None:
        """First-order low-passed backward difference of the mocap positions."""
        if not all(math.isfinite(v) for v in position):
            self.estimate.rejected += 1
            return None
        velocity, last = self._mocap_velocity, self._mocap_time
        if last is None or t <= last:  # nothing to difference against (yet): keep the sample
            velocity.hold(tuple(position))
            self._mocap_time = t if last is None else last
            return None if last is None else velocity.value
        dt = t - last
        velocity.update(tuple(position), dt, _core.low_pass_blend(dt, self.options.mocap_velocity_tau))
        self._mocap_time = t
        return velocity.value

    def take_rates(self, rates) -> None:
        if all(math.isfinite(v) for v in rates):
            self.estimate.rates = frames.rates_frd_to_core(*rates)

    def take_attitude(self, q, rates) -> None:
        if all(math.isfinite(v) for v in q) and abs(sum(v * v for v in q) - 1.0) < 0.01:
            self.estimate.attitude = frames.attitude_ned_to_core(*frames.euler_from_quaternion(q))
        if rates is not None:
            self.take_rates(rates)

    def accept(self, position, velocity, stamp: float) -> bool:
        """Reject NaN, Inf and implausible jumps; count them; keep what passes for the core.

        The jump allowed grows with the shorter of the estimates' own spacing and the host's
        (at least a period): a stamp far ahead buys no larger jump, nor does a late cycle."""
        e = self.estimate
        gap = 0.0
        if e.position is not None:
            own = stamp - e.stamp
            gap = max(self.period, min(own if math.isfinite(own) else 0.0,
                                       time.monotonic() - e.received))
        if not (math.isfinite(stamp) and
                estimates.plausible(position, velocity, e.position, gap, self.config.max_speed)):
            e.rejected += 1
            return False
        e.position, e.velocity = tuple(position), tuple(velocity)
        e.stamp = stamp
        e.received = time.monotonic()
        if e.attitude is not None:
            if len(self.pending) >= PENDING_ESTIMATES:
                self.pending.popleft()
                self.loop.dropped += 1
            self.pending.append(self.sample())
        return True

    def sample(self) -> EstimateSample:
        """The estimate as it stands now, for the core."""
        e = self.estimate
        return EstimateSample(e.position, e.velocity, e.attitude, e.rates, e.stamp)

    def take_pending(self) -> list[EstimateSample]:
        """The estimates accepted since the last call, oldest first."""
        samples = list(self.pending)
        self.pending.clear()
        return samples

    def estimate_age(self) -> float:
        return time.monotonic() - self.estimate.received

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

    def hand_back(self, reason: str, mode: str) -> None:
        """Stop commanding and ask the autopilot to take over (hold or land)."""
        self.say(f"{reason}: asking the autopilot to {mode}")
        for _ in range(3):
            self.request_mode(mode)
        self.log.write({"wall_time": time.time(), "phase": f"handback_{mode}", "mode": self.mode,
                        "estimate_age": self.estimate_age()})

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
    def on_signal(self, signum, frame) -> None:
        self.signal = signal.Signals(signum).name

    def run(self) -> FlightResult:
        previous = {s: signal.signal(s, self.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self.say(f"running at {raise_priority(self.options.priority)}")
            self.say(f"waiting for an autopilot heartbeat on {self.options.connection}")
            return self.fly()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
            self.log.close()
            self.link.close()
            if self.mocap is not None:
                self.mocap.close()

    def fly(self) -> FlightResult:
        """The fixed-rate loop: each cycle reads the inputs, steps the supervisor and does what
        it decides, until the supervisor ends the flight."""
        flight_state = _ControlledFlight(self)
        self._deadline = time.monotonic()
        self._last_start: float | None = None
        while True:
            started, period = self.start_cycle()
            decision = self.step_supervisor(started, flight_state)
            flight_state.act(decision, started, period)
            if decision.exit_code is not None:
                return self.finish(decision)

    def start_cycle(self) -> tuple[float, float]:
        """Read the inputs until the cycle starts and keep the schedule; returns the cycle's
        start (monotonic s) and the time since the last cycle's start."""
        scheduled = self.options.clock == "wall" or self.supervisor.phase == Phase.waiting
        self.read_inputs(scheduled)
        started = time.monotonic()
        if scheduled:
            self.keep_schedule(started)
        self.loop.cycles += 1
        period = started - self._last_start if self._last_start is not None else self.period
        self._last_start = started
        self.send_heartbeat(started)
        return started, period

    def read_inputs(self, scheduled: bool) -> None:
        """On the fixed-rate schedule, read until the next deadline within the cycle's budget;
        on the vehicle's clock, until a fresh estimate arrives."""
        if scheduled:
            self.read_until(self._deadline)
        else:
            self.read_for_estimate(self.config.estimate_timeout)

    def keep_schedule(self, started: float) -> None:
        """Count a late start (overrun) and the deadlines it passed (skipped, never replayed);
        then set the next deadline."""
        late = started - self._deadline
        if late >= self.period:  # deadlines passed while we were away: skip them
            missed = int(late // self.period)
            self.loop.skipped += missed
            self._deadline += missed * self.period
        if late > 0.5 * self.period:
            self.loop.overruns += 1
        self._deadline += self.period

    def step_supervisor(self, now: float, state: "_ControlledFlight") -> Decision:
        """The supervisor's decision for this cycle; says so once the autopilot is connected."""
        before = self.supervisor.phase
        decision = self.supervisor.step(self.inputs(now, state))
        if before == Phase.waiting and decision.phase != Phase.waiting:
            state.announce_connection()
        return decision

    def inputs(self, now: float, state: "_ControlledFlight") -> SupervisorInputs:
        ready, refusal = self.preconditions(now)
        e = self.estimate
        clock = e.stamp if self.options.clock == "vehicle" and math.isfinite(e.stamp) else now
        return SupervisorInputs(
            now=now, clock=clock, autopilot_seen=self.autopilot is not None,
            last_autopilot_message=self.last_autopilot_message, estimate_time=e.received,
            position=e.position, attitude_known=e.attitude is not None, ready=ready,
            refusal=refusal, mode=self.mode,
            offboard_mode=modes.offboard_mode(self.autopilot) if self.autopilot is not None else "",
            mode_denied=self.mode_denied, signal=self.signal,
            trajectory_done=state.trajectory_done(clock), controller_fault=state.fault)

    def finish(self, decision: Decision) -> FlightResult:
        counters = {"rejected_estimates": self.estimate.rejected,
                    "controller_rejections": self.controller.rejected,
                    **{f"loop_{k}": v for k, v in vars(self.loop).items()},
                    **{f"link_{k}": v for k, v in vars(self.link.counters).items()}}
        status = decision.status
        refused = self.link.counters.bad_signature
        if refused and self.autopilot is None:  # say why the autopilot was never heard
            status += (f" ({refused} frames refused for their signature: unsigned, or signed with "
                       "another key; use the same --signing-key on both ends)")
        self.say(f"{status}; log: {self.options.log_path}")
        self.say("counters: " + ", ".join(f"{k} {v}" for k, v in counters.items()))
        return FlightResult(status, decision.exit_code, counters=counters)


class _ControlledFlight:
    """What one flight does with the supervisor's decisions: set-points, the reference, the log.

    The trajectory's time (``elapsed``) is the sum of the controller's steps, each the spacing
    of two estimates' own timestamps: the reference and the controller advance on one clock."""

    def __init__(self, runtime: OffboardRuntime):
        self.rt = runtime
        self.duration = runtime.options.duration or runtime.scenario.duration
        self.reference = None
        self.elapsed: float | None = None   # s of trajectory flown (None: not started)
        self.last_stamp = math.nan
        self.last_setpoint = None
        self.fault: str | None = None  # the core's, with the flight's time: the supervisor ends on it

    def announce_connection(self) -> None:
        rt = self.rt
        name = "PX4" if rt.autopilot == modes.PX4 else "ArduPilot"
        peer = rt.link.peer
        where = f" at {peer[0]}:{peer[1]}" if peer else ""
        rt.say(f"connected to {name} (system {rt.options.target_system}, component "
               f"{rt.link.peer_component}){where}, mode {rt.mode}")

    def trajectory_done(self, clock: float) -> bool:
        return self.elapsed is not None and self.elapsed >= self.duration - 1e-9

    def act(self, decision: Decision, started: float, period: float) -> None:
        """Do what the supervisor decided: hand back, nothing, neutral set-points or control."""
        rt = self.rt
        if decision.action == Action.hand_back:
            rt.hand_back(decision.status, decision.handback)
            return
        if decision.action in (Action.stop, Action.wait):
            rt.pending.clear()
            return
        row = self.log_row(decision, period)
        if decision.action == Action.stream_neutral:
            rt.pending.clear()  # the flight's samples start once it controls
            self.stream_neutral(decision, row)
            return
        if decision.entered_offboard:
            self.start()
        self.control(row, started)

    def log_row(self, decision: Decision, period: float) -> dict:
        """The log row's fields that every streaming cycle has: phase, estimate, loop counters."""
        rt = self.rt
        e = rt.estimate
        row = {"wall_time": time.time(), "mode": rt.mode, "phase": decision.phase.value,
               "estimate_age": rt.estimate_age(),
               "rejected": e.rejected + rt.controller.rejected, "loop_period": period,
               "loop_jitter": period - rt.period, "overruns": rt.loop.overruns,
               "skipped": rt.loop.skipped, "held": rt.loop.held,
               "caught_up": rt.loop.caught_up}
        row.update(self.estimate_fields(rt.sample()))
        return row

    @staticmethod
    def estimate_fields(sample: EstimateSample) -> dict:
        fields = dict(zip(("x", "y", "z"), sample.position))
        fields.update(zip(("vx", "vy", "vz"), sample.velocity))
        fields.update(zip(("roll", "pitch", "yaw"), sample.attitude))
        return fields

    def stream_neutral(self, decision: Decision, row: dict) -> None:
        """Neutral set-points: level at the current heading, hover thrust; nothing adapts."""
        rt = self.rt
        rt.send_setpoint(0.0, 0.0, rt.estimate.attitude[2], rt.config.hover_thrust)
        if decision.request_mode:
            rt.request_mode("offboard")
        row["time"] = 0.0
        rt.log.write(row)

    def start(self) -> None:
        rt = self.rt
        self.reference = None  # made at the first step, from the estimate it steps on
        self.elapsed = None
        rt.say(f"{modes.offboard_mode(rt.autopilot)}: flying {rt.scenario.name} with "
               f"{rt.options.law} for {self.duration:g} s")

    def reference_from(self, sample: EstimateSample):
        """The trajectory, anchored (with ``anchor = "current"``) at the first estimate flown."""
        rt = self.rt
        offset = (0.0, 0.0, 0.0)
        if rt.config.anchor == "current":
            start = configuration.trajectory_params(rt.scenario).center
            offset = tuple(p - c for p, c in zip(sample.position, start))
        return configuration.reference_generator(rt.scenario, offset)

    def step_dt(self, stamp: float) -> float:
        """The spacing of the estimate's own timestamp from the last step's, bounded; a period
        for the first step or after the autopilot restarted."""
        # timestamps have microsecond resolution at best: the difference rounded to it
        gap, self.last_stamp = round(stamp - self.last_stamp, 6), stamp
        if not (math.isfinite(gap) and gap > 0):
            return self.rt.period
        return min(max(gap, 0.25 * self.rt.period), self.rt.config.estimate_timeout)

    def control(self, row: dict, started: float) -> None:
        """One controlled cycle: the core stepped over every estimate that arrived since the
        last cycle, oldest first, each logged; the last command sent. Without a fresh estimate,
        the last set-point again (counted as held); before the first, the neutral one."""
        rt = self.rt
        samples = rt.take_pending()
        if not samples and self.last_setpoint is None:  # no estimate yet since offboard began
            rt.send_setpoint(0.0, 0.0, rt.estimate.attitude[2], rt.config.hover_thrust)
            rt.log.write({**row, "time": 0.0})
            return
        if not samples:
            rt.loop.held += 1
            command, thrust, ref = self.last_setpoint
            self.log_control(row, ref, command, thrust, math.nan, started)
        elif len(samples) > 1:
            rt.loop.caught_up += 1
        for sample in samples:
            if self.trajectory_done(0.0):  # a late cycle never steps past the trajectory's end
                break
            if self.reference is None:
                self.reference = self.reference_from(sample)
            dt = self.step_dt(sample.stamp)
            self.elapsed = 0.0 if self.elapsed is None else self.elapsed + dt
            ref = self.reference.update(self.elapsed, dt)
            command = rt.controller.update(core_estimate(sample), ref, dt)
            if self.fault is None and (fault := rt.controller.fault) is not None:
                self.fault = f"{fault} at t = {self.elapsed:.6f} s"
            thrust = frames.normalised_thrust(command.thrust, rt.mass, flight.GRAVITY,
                                              rt.config.hover_thrust)
            self.last_setpoint = (command, thrust, ref)
            step_row = {**row, **self.estimate_fields(sample), "estimate_stamp": sample.stamp}
            self.log_control(step_row, ref, command, thrust, dt, started)
        command, thrust, _ = self.last_setpoint
        rt.send_setpoint(command.roll, command.pitch, command.yaw, thrust)

    def log_control(self, row: dict, ref, command, thrust: float, dt: float,
                    started: float) -> None:
        """Write one row: commands, reference, gains, estimates and timing (controller_dt NaN on
        a held cycle)."""
        rt = self.rt
        row.update(time=self.elapsed, roll_cmd=command.roll, pitch_cmd=command.pitch,
                   yaw_cmd=command.yaw, thrust_cmd=command.thrust, thrust_normalised=thrust,
                   tilt_cmd=_core.total_tilt(command.roll, command.pitch),
                   tilt_limited=float(command.tilt_limited), thrust_limited=float(command.thrust_limited),
                   controller_dt=dt, compute_time=time.monotonic() - started)
        row.update(zip(("x_ref", "y_ref", "z_ref"), ref.position))
        row.update(zip(("vx_ref", "vy_ref", "vz_ref"), ref.velocity))
        row.update(zip(flight.GAIN_NAMES, rt.controller.gains))
        row.update(zip(flight.DISTURBANCE_NAMES, rt.controller.disturbance_estimates))
        row.update(zip(("c_x", "c_y", "c_z"), command.learning_signals))
        rt.log.write(row)


def core_estimate(sample: EstimateSample):
    """The core's VehicleEstimate of one sample."""
    est = _core.VehicleEstimate()
    est.position, est.velocity, est.rates = sample.position, sample.velocity, sample.rates
    est.roll, est.pitch, est.yaw = sample.attitude
    return est
