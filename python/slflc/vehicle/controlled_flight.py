"""What one offboard flight does with the supervisor's decisions, whatever carries them (MAVLink
or ROS 2): neutral set-points, the reference, the core stepped once per estimate, the log."""

from __future__ import annotations

import math
import time
from slflc import _core
from slflc.sim import flight
from slflc.scenario import configuration
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.estimate_stream import EstimateSample
from slflc.vehicle.supervisor import Action, Decision


class ControlledFlight:
    """What one flight does with the supervisor's decisions: set-points, the reference, the log.

    The trajectory's time (``elapsed``) is the sum of the controller's steps, each the spacing
    of two estimates' own timestamps: the reference and the controller advance on one clock."""

    def __init__(self, runtime):  # an slflc.vehicle.offboard.OffboardLoop
        self.rt = runtime
        self.duration = runtime.options.duration or runtime.scenario.duration
        self.reference = None
        self.elapsed: float | None = None   # s of trajectory flown (None: not started)
        self.last_stamp = math.nan
        self.last_setpoint = None
        self.fault: str | None = None  # the core's, with the flight's time: the supervisor ends on it

    def announce_connection(self) -> None:
        self.rt.say(f"{self.rt.connection_text()}, mode {self.rt.mode}")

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
