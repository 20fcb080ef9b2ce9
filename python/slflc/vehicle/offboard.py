"""The offboard flight's loop, whatever carries its messages: the fixed-rate schedule, the
supervisor's decisions and what they do. A transport (MAVLink in :mod:`slflc.vehicle.runtime`,
ROS 2 in :mod:`slflc.vehicle.ros2.node`) subclasses :class:`OffboardLoop` and gives it its inputs
(estimates, the autopilot's mode) and its outputs (set-points, mode requests): the supervisor, the
core and the log are the same object code on both, so the same estimates give the same commands.

The loop runs on a monotonic deadline schedule at the scenario's rate. Between deadlines the
transport reads its inputs within a per-cycle budget, so that no input rate can starve it; a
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

import gc
import math
import signal
import time
from dataclasses import dataclass, field

from slflc.scenario import checks
from slflc.scenario import configuration
from slflc.scenario.schema import Scenario
from slflc.vehicle import modes
from slflc.vehicle.controlled_flight import ControlledFlight
from slflc.vehicle.estimate_stream import EstimateIntake, LoopCounters
from slflc.vehicle.flight_log import FlightLogWriter
from slflc.vehicle.supervisor import (Decision, FlightSupervisor, Phase, SupervisorConfig,
                                      SupervisorInputs)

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


@dataclass
class FlightResult:
    status: str
    exit_code: int
    counters: dict = field(default_factory=dict)


class OffboardLoop(EstimateIntake):
    """The loop and the supervisor; a transport subclass supplies ``read_until``,
    ``read_for_estimate``, ``send_heartbeat``, ``send_setpoint``, ``request_mode``,
    ``preconditions``, ``connection_text``, ``waiting_text``, ``transport_counters`` and
    ``close_transport``, and sets ``autopilot``, ``mode``, ``mode_denied`` and
    ``last_autopilot_message`` from what it reads."""

    def __init__(self, scenario: Scenario, options):
        self.scenario = scenario
        self.options = options
        self.config = scenario.flight
        self.controller = checks.position_controller(scenario, options.law)
        self.mass = configuration.model_mass(scenario)
        self.period = 1.0 / self.config.rate_hz
        self.log = FlightLogWriter(options.log_path)
        self.init_estimates(options.mocap_velocity_tau)
        self.autopilot: int | None = None
        self.mode = "unknown"
        self.mode_denied = False
        self.last_autopilot_message = -math.inf
        self.signal: str | None = None
        self.loop = LoopCounters()
        self.supervisor = FlightSupervisor(SupervisorConfig(
            connect_timeout=options.heartbeat_timeout,
            stream_before_switch=options.stream_before_switch, mode_timeout=options.mode_timeout,
            estimate_timeout=self.config.estimate_timeout, link_timeout=options.link_timeout,
            failsafe=self.config.failsafe, geofence_min=tuple(self.config.geofence_min),
            geofence_max=tuple(self.config.geofence_max)))
        self.events: list[str] = []

    def say(self, text: str) -> None:
        self.events.append(text)
        if not self.options.quiet:
            print(text, flush=True)

    def take_mode(self, autopilot: int, mode: str) -> None:
        """The autopilot's current mode, as its transport heard it; what arrived before a change
        is of the previous mode."""
        self.autopilot = autopilot
        if mode != self.mode:
            self.pending.clear()
        self.mode = mode

    def hand_back(self, reason: str, mode: str) -> None:
        """Stop commanding and ask the autopilot to take over (hold or land)."""
        self.say(f"{reason}: asking the autopilot to {mode}")
        for _ in range(3):
            self.request_mode(mode)
        self.log.write({"wall_time": time.time(), "phase": f"handback_{mode}", "mode": self.mode,
                        "estimate_age": self.estimate_age()})

    # ---- the flight -------------------------------------------------------------------------
    def on_signal(self, signum, frame) -> None:
        self.signal = signal.Signals(signum).name

    def run(self) -> FlightResult:
        previous = {s: signal.signal(s, self.on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            self.say(f"running at {raise_priority(self.options.priority)}")
            self.say(self.waiting_text())
            # what was set up stays out of the collector's full passes: a full pass over a
            # process that has loaded the CLI, pandas and a bag writer's type tables stalled the
            # loop for 170 ms once a flight (measured on the ROS 2 node)
            gc.collect()
            gc.freeze()
            return self.fly()
        finally:
            gc.unfreeze()  # the set-up is the collector's again (rclpy's teardown needs it)
            for s, handler in previous.items():
                signal.signal(s, handler)
            self.log.close()
            self.close_transport()

    def fly(self) -> FlightResult:
        """The fixed-rate loop: each cycle reads the inputs, steps the supervisor and does what
        it decides, until the supervisor ends the flight."""
        flight_state = ControlledFlight(self)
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

    def step_supervisor(self, now: float, state: ControlledFlight) -> Decision:
        """The supervisor's decision for this cycle; says so once the autopilot is connected."""
        before = self.supervisor.phase
        decision = self.supervisor.step(self.inputs(now, state))
        if before == Phase.waiting and decision.phase != Phase.waiting:
            state.announce_connection()
        return decision

    def inputs(self, now: float, state: ControlledFlight) -> SupervisorInputs:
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
                    **self.transport_counters()}
        status = self.status_note(decision.status)
        self.say(f"{status}; log: {self.options.log_path}")
        self.say("counters: " + ", ".join(f"{k} {v}" for k, v in counters.items()))
        return FlightResult(status, decision.exit_code, counters=counters)

    def status_note(self, status: str) -> str:
        """The final status, with what the transport knows of why it ended so."""
        return status
