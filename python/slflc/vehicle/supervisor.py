"""The decisions of ``slflc fly`` as a pure state machine: no sockets, no files, no clock of its
own. The runtime steps it once per control cycle with the time and the latest inputs and does
what the returned decision says; the tests step it with a fake clock.

Phases: ``waiting`` (for an autopilot heartbeat, an estimate and the preconditions), ``streaming``
(neutral set-points before asking for the mode, as PX4 requires), ``requesting`` (asking for the
offboard mode until it is granted or the time runs out), ``offboard`` (the controller flies) and
``done``. In every phase a signal, a stale estimate or a lost link ends the flight; in offboard,
a fault of the controller's laws (a learnt gain outside (0, inf)) fails safe, leaving the geofence lands, the pilot leaving the mode stops commanding at once, and the end of
the trajectory hands control back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum


class Phase(str, Enum):
    """Where the flight is: see the module's description."""

    waiting = "waiting"
    streaming = "streaming"
    requesting = "requesting"
    offboard = "offboard"
    done = "done"


class Action(str, Enum):
    """What the runtime does this cycle."""

    wait = "wait"                      # send nothing but the heartbeat
    stream_neutral = "stream_neutral"  # level, hover-thrust set-points; nothing adapts
    control = "control"                # the controller's set-points
    hand_back = "hand_back"            # ask the autopilot to hold or land, then end
    stop = "stop"                      # end without asking anything


@dataclass(frozen=True)
class SupervisorConfig:
    """The supervisor's timeouts, failsafe and geofence.

    Parameters
    ----------
    connect_timeout, stream_before_switch, mode_timeout, mode_retry : float
        s: to see an autopilot, an estimate and the preconditions; of neutral set-points before
        asking for the mode; for the mode to be granted; between two requests.
    estimate_timeout, link_timeout : float
        s without a fresh estimate, or without any autopilot message, before the failsafe.
    failsafe : str
        What a lost estimate or link asks the autopilot for: 'hold' or 'land'.
    geofence_min, geofence_max : tuple of float
        The box (m, core frame) the vehicle must stay in; leaving it lands.
    """

    connect_timeout: float = 10.0       # s for heartbeat, estimate and preconditions
    stream_before_switch: float = 1.0   # s of neutral set-points before the mode request
    mode_timeout: float = 5.0           # s for the autopilot to grant the mode
    mode_retry: float = 0.5             # s between mode requests
    estimate_timeout: float = 0.2       # s without a fresh estimate
    link_timeout: float = 0.5           # s without any message from the autopilot
    failsafe: str = "hold"              # what a lost estimate or link asks for: hold or land
    geofence_min: tuple = (-5.0, -5.0, -0.3)
    geofence_max: tuple = (5.0, 5.0, 5.0)


@dataclass(frozen=True)
class SupervisorInputs:
    """What the runtime knows at one cycle.

    Parameters
    ----------
    now : float
        Monotonic time (s), for ages and timeouts.
    clock : float
        The flight's clock (s, wall or vehicle), for durations.
    autopilot_seen, attitude_known, ready : bool
        An autopilot heartbeat has arrived; an attitude is known; the preconditions are
        confirmed.
    last_autopilot_message, estimate_time : float
        ``now`` of the autopilot's last message and of the last valid estimate.
    position : tuple of float or None
        The latest position (core frame), None before the first.
    refusal : str or None
        A precondition that failed.
    mode, offboard_mode : str
        The autopilot's mode and the name of the one to fly in.
    mode_denied : bool
        The autopilot denied the last mode request.
    signal : str or None
        The signal received (SIGINT, SIGTERM), if any.
    trajectory_done : bool
        The trajectory has been flown to its end.
    controller_fault : str or None
        Why the core's laws can no longer fly (a learnt gain left (0, inf), a law's state its
        range), as the core's position controller reports it; None while they can.
    """

    now: float                           # s, monotonic: ages and timeouts
    clock: float                         # s, the flight's clock (wall or vehicle): durations
    autopilot_seen: bool = False
    last_autopilot_message: float = -math.inf  # `now` of the autopilot's last message
    estimate_time: float = -math.inf     # `now` of the last valid estimate
    position: tuple | None = None
    attitude_known: bool = False
    ready: bool = True                   # preconditions confirmed (ArduPilot's GUID_OPTIONS)
    refusal: str | None = None           # a precondition that failed
    mode: str = "unknown"
    offboard_mode: str = "offboard"
    mode_denied: bool = False            # the autopilot answered DENIED to the last request
    signal: str | None = None            # SIGINT / SIGTERM received
    trajectory_done: bool = False
    controller_fault: str | None = None  # the core's position controller's fault, if any


@dataclass(frozen=True)
class Decision:
    """What to do this cycle.

    Parameters
    ----------
    action : Action
    phase : Phase
        The phase after this step.
    request_mode : bool
        Send the offboard mode request this cycle.
    entered_offboard : bool
        This is the first controlled cycle.
    handback : str or None
        With ``Action.hand_back``: 'hold' or 'land'.
    status : str
        Why the flight ends, when it does.
    exit_code : int or None
        Set when the flight ends: 0, 1 (failsafe) or 2 (refused).
    """

    action: Action
    phase: Phase
    request_mode: bool = False           # send the offboard mode request this cycle
    entered_offboard: bool = False       # the first controlled cycle
    handback: str | None = None          # 'hold' or 'land' with Action.hand_back
    status: str = ""
    exit_code: int | None = None         # set when the flight ends: 0, 1 (failsafe) or 2 (refused)


class FlightSupervisor:
    """The decisions of ``slflc fly``, stepped once a cycle.

    Parameters
    ----------
    config : SupervisorConfig
    """

    def __init__(self, config: SupervisorConfig):
        self.config = config
        self.phase = Phase.waiting
        self._since: float | None = None      # `clock` when the phase began
        self._waiting_since: float | None = None
        self._last_request = -math.inf
        self._final: Decision | None = None

    def step(self, i: SupervisorInputs) -> Decision:
        """Decide this cycle's action from the inputs.

        Parameters
        ----------
        i : SupervisorInputs

        Returns
        -------
        Decision
            The decision that ends the flight carries its ``exit_code``; every step after it
            returns ``Action.stop`` in phase ``done`` with the same status and code.
        """
        if self._final is not None:
            return self._final
        handler = {Phase.waiting: self._waiting, Phase.streaming: self._streaming,
                   Phase.requesting: self._requesting, Phase.offboard: self._offboard}[self.phase]
        decision = handler(i)
        if decision.exit_code is not None:
            self.phase = Phase.done
            self._final = Decision(Action.stop, Phase.done, status=decision.status,
                                   exit_code=decision.exit_code)
        return decision

    # ---- helpers ------------------------------------------------------------------------------
    def _enter(self, phase: Phase, i: SupervisorInputs) -> None:
        self.phase, self._since = phase, i.clock

    def _end(self, status: str, code: int, handback: str | None = None) -> Decision:
        action = Action.hand_back if handback else Action.stop
        return Decision(action, self.phase, handback=handback, status=status, exit_code=code)

    def _lost(self, i: SupervisorInputs) -> str | None:
        """Why the inputs can no longer be trusted, if they cannot."""
        age = i.now - i.estimate_time
        if age > self.config.estimate_timeout:
            return f"no fresh estimate for {age:.3f} s"
        silent = i.now - i.last_autopilot_message
        if silent > self.config.link_timeout:
            return f"no message from the autopilot for {silent:.3f} s"
        return None

    def _inside_geofence(self, position) -> bool:
        c = self.config
        return all(lo <= p <= hi for p, lo, hi in zip(position, c.geofence_min, c.geofence_max))

    # ---- phases -------------------------------------------------------------------------------
    def _waiting(self, i: SupervisorInputs) -> Decision:
        if self._waiting_since is None:
            self._waiting_since = i.now
        if i.signal:
            return self._end(f"interrupted by {i.signal} before taking control", 0)
        if i.refusal:
            return self._end(f"refused: {i.refusal}", 2)
        if (i.autopilot_seen and i.position is not None and i.attitude_known and i.ready
                and self._lost(i) is None):
            if not self._inside_geofence(i.position):
                return self._end("refused: the vehicle is outside the geofence", 2)
            self._enter(Phase.streaming, i)
            return Decision(Action.stream_neutral, self.phase)
        if i.now - self._waiting_since > self.config.connect_timeout:
            missing = ("autopilot heartbeat" if not i.autopilot_seen
                       else "position and attitude estimate" if i.position is None or not i.attitude_known
                       else "fresh estimate" if self._lost(i) else "answer about the preconditions")
            return self._end(f"refused: connection: no {missing} within "
                             f"{self.config.connect_timeout:g} s", 2)
        return Decision(Action.wait, self.phase)

    def _streaming(self, i: SupervisorInputs) -> Decision:
        if i.signal:
            return self._end(f"interrupted by {i.signal} before taking control", 0)
        if (why := self._lost(i)) is not None:
            return self._end(f"failsafe: {why} before taking control", 1)
        if i.mode == i.offboard_mode:
            return self._take_control(i)
        if i.clock - self._since >= self.config.stream_before_switch:
            self._enter(Phase.requesting, i)
            return self._requesting(i)
        return Decision(Action.stream_neutral, self.phase)

    def _requesting(self, i: SupervisorInputs) -> Decision:
        c = self.config
        if i.signal:
            return self._end(f"interrupted by {i.signal}", 0, "hold")
        if (why := self._lost(i)) is not None:
            return self._end(f"failsafe: {why}", 1, c.failsafe)
        if i.mode == i.offboard_mode:
            return self._take_control(i)
        if i.clock - self._since > c.mode_timeout:
            how = "denied" if i.mode_denied else "not granted"
            return self._end(f"refused: {i.offboard_mode} {how} within {c.mode_timeout:g} s", 2)
        request = i.clock - self._last_request >= c.mode_retry
        if request:
            self._last_request = i.clock
        return Decision(Action.stream_neutral, self.phase, request_mode=request)

    def _take_control(self, i: SupervisorInputs) -> Decision:
        self._enter(Phase.offboard, i)
        return Decision(Action.control, self.phase, entered_offboard=True)

    def _offboard(self, i: SupervisorInputs) -> Decision:
        if i.signal:
            return self._end(f"interrupted by {i.signal}", 0, "hold")
        if (why := self._lost(i)) is not None:
            return self._end(f"failsafe: {why}", 1, self.config.failsafe)
        if i.controller_fault:
            return self._end(f"diverged: {i.controller_fault}", 1, self.config.failsafe)
        if not self._inside_geofence(i.position):
            return self._end("failsafe: left the geofence", 1, "land")
        if i.mode != i.offboard_mode:
            return self._end(f"pilot took control: mode is {i.mode}", 0)
        if i.trajectory_done:
            return self._end("completed: trajectory flown", 0, "hold")
        return Decision(Action.control, self.phase)
