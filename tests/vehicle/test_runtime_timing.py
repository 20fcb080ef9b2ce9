"""The runtime's commands do not depend on the host's timing: the same estimate sequence, delivered
with random wall-clock jitter and late cycles, gives bit-identical commands.

The real OffboardRuntime flies against a scripted PX4 on a simulated clock: its link and its
``time`` are replaced, nothing else. The scripted autopilot streams a fixed estimate sequence
(10 ms apart in its own timestamps) once it has switched to offboard; each message arrives at its
stamp plus a random latency, and the host stalls at random, as a busy companion computer does."""

from __future__ import annotations

import math
import random
import types

import numpy as np
import pytest

from slflc.vehicle import controlled_flight, estimate_stream, modes, offboard, runtime
from slflc.vehicle.flight_log import read_log
from slflc.vehicle.link import MAV, LinkCounters
from slflc.scenario import parse_scenario

STEP = 0.01  # s between the autopilot's estimates
SEQUENCE_EPOCH_MS = 100_000  # the sequence's first stamp (ms)


class SimulatedClock:
    """Monotonic time that advances only when the runtime sleeps or polls, plus host stalls."""

    def __init__(self, stalls: random.Random | None):
        self.now = 1000.0
        self.stalls = stalls

    def monotonic(self) -> float:
        return self.now

    def time(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(0.0, seconds)
        self.stall()

    def stall(self) -> None:
        """A host busy elsewhere: now and then 0-20 ms lost."""
        if self.stalls is not None and self.stalls.random() < 0.1:
            self.now += self.stalls.uniform(0.0, 0.020)


class ScriptedPx4:
    """A link to a PX4 that streams a fixed estimate sequence once offboard is granted.

    Before offboard it sends a hover estimate; after, sample k of the sequence is stamped
    k * STEP from the switch's own time and arrives at its stamp plus 0-``latency`` s (never
    before the previous message)."""

    def __init__(self, clock: SimulatedClock, latency: float, seed: int):
        self.clock = clock
        self.latency = latency
        self.random = random.Random(seed)
        self.mav = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
        self.counters = LinkCounters()
        self.peer, self.peer_component = ("127.0.0.1", 14580), 1
        self.mode = "posctl"
        self.queue: list[tuple[float, object]] = []  # (arrival, message), in order
        self.boot = clock.now
        self.next_stamp = 0.0        # autopilot time of the next estimate
        self.sequence_start: float | None = None
        self.sent: list[tuple] = []  # SET_ATTITUDE_TARGET while offboard: (q, thrust)

    # what the runtime calls
    def send(self, msg) -> None:
        self.produce()  # what the autopilot sent before it handles this
        kind = msg.get_type()
        if kind == "COMMAND_LONG" and msg.command == MAV.MAV_CMD_DO_SET_MODE:
            name = modes.decode_set_mode(modes.PX4, msg.param2, msg.param3)
            if name == "offboard" and self.mode != "offboard":
                self.mode = "offboard"
                self.sequence_start = self.next_stamp
                self.deliver(self.heartbeat())
        elif kind == "SET_ATTITUDE_TARGET" and self.mode == "offboard":
            self.sent.append((tuple(msg.q), msg.thrust))

    def poll(self, timeout: float = 0.0, max_datagrams: int | None = None) -> list:
        self.produce()
        if not self.queue or self.queue[0][0] > self.clock.now:
            arrival = self.queue[0][0] if self.queue else math.inf
            self.clock.now = min(self.clock.now + timeout, max(self.clock.now, arrival))
            self.produce()
        out = []
        while self.queue and self.queue[0][0] <= self.clock.now and (
                max_datagrams is None or len(out) < max_datagrams):
            out.append(self.queue.pop(0)[1])
        self.counters.datagrams += len(out)
        self.clock.stall()
        return out

    def close(self) -> None:
        pass

    # the autopilot's side
    def deliver(self, msg) -> None:
        last = self.queue[-1][0] if self.queue else -math.inf
        arrival = max(last, self.clock.now + self.random.uniform(0.0, self.latency))
        self.queue.append((arrival, self.mav.decode(bytearray(msg.pack(self.mav)))))

    def heartbeat(self):
        return self.mav.heartbeat_encode(MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_PX4,
                                         MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV.MAV_MODE_FLAG_SAFETY_ARMED,
                                         modes.custom_mode(modes.PX4, self.mode), MAV.MAV_STATE_ACTIVE)

    def produce(self) -> None:
        """Every message the autopilot has sent by now (its clock runs with the host's)."""
        while self.boot + self.next_stamp <= self.clock.now:
            stamp = self.next_stamp
            if round(stamp / STEP) % 20 == 0:
                self.deliver(self.heartbeat())
            k = None if self.sequence_start is None else round((stamp - self.sequence_start) / STEP)
            x, y, z, vx, vy = estimate_at(k)
            # the sequence's own stamps whenever it starts: the same sequence every time
            ms = int(round(stamp * 1000)) if k is None else SEQUENCE_EPOCH_MS + 10 * k
            self.deliver(self.mav.attitude_quaternion_encode(ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
            # core (x north, y west, z up) -> NED
            self.deliver(self.mav.local_position_ned_encode(ms, x, -y, -z, vx, -vy, 0.0))
            self.next_stamp = round(stamp + STEP, 9)


def estimate_at(k: int | None) -> tuple:
    """The vehicle's estimate: hovering at (0, 0, 1.5) before the sequence; then drifting on a
    fixed, irregular path the controller must work against."""
    if k is None:
        return 0.0, 0.0, 1.5, 0.0, 0.0
    t = k * STEP
    return (0.3 * math.sin(1.3 * t), 0.2 * math.sin(2.1 * t + 0.4), 1.5 + 0.1 * math.sin(0.7 * t),
            0.39 * math.cos(1.3 * t), 0.42 * math.cos(2.1 * t + 0.4))


def fly(tmp_path, monkeypatch, name: str, stall_seed: int | None, latency: float):
    clock = SimulatedClock(random.Random(stall_seed) if stall_seed is not None else None)
    simulated_time = types.SimpleNamespace(monotonic=clock.monotonic, time=clock.time, sleep=clock.sleep)
    for module in (runtime, offboard, controlled_flight, estimate_stream):  # the loop's modules
        monkeypatch.setattr(module, "time", simulated_time)
    scenario = parse_scenario({"name": "jitter", "duration": 3.0,
                               "trajectory": {"kind": "figure_eight", "center": [0.0, 0.0, 1.5]}})
    options = runtime.RuntimeOptions(connection="udpout:127.0.0.1:9", log_path=str(tmp_path / f"{name}.csv"),
                                     quiet=True, stream_before_switch=0.2)
    rt = runtime.OffboardRuntime(scenario, options)
    rt.link.close()
    autopilot = ScriptedPx4(clock, latency, seed=7 if stall_seed is None else stall_seed)
    rt.link = autopilot
    result = rt.run()
    log = read_log(tmp_path / f"{name}.csv")
    steps = log[(log["phase"] == "offboard") & np.isfinite(log["controller_dt"])]
    return result, steps, autopilot


def test_commands_are_bit_identical_under_random_jitter_and_late_cycles(tmp_path, monkeypatch):
    result, quiet, _ = fly(tmp_path, monkeypatch, "quiet", None, 0.0)
    assert result.exit_code == 0, result.status
    assert len(quiet) >= 295  # every estimate of the 3 s stepped on, once
    columns = ["estimate_stamp", "controller_dt", "roll_cmd", "pitch_cmd", "yaw_cmd", "thrust_cmd"]
    for seed in (1, 2, 3):
        result, busy, autopilot = fly(tmp_path, monkeypatch, f"busy{seed}", seed, 0.020)
        assert result.exit_code == 0, result.status
        assert result.counters["loop_caught_up"] > 10, result.counters  # late cycles happened
        assert result.counters["loop_held"] > 10, result.counters       # and empty ones
        n = min(len(quiet), len(busy))
        assert n >= 295
        # the commands, step by step, to the bit
        np.testing.assert_array_equal(busy[columns].to_numpy()[:n], quiet[columns].to_numpy()[:n])
        # and the trajectory's time is the estimates' own
        stamps = busy["estimate_stamp"].to_numpy()[:n]
        np.testing.assert_allclose(busy["time"].to_numpy()[:n], stamps - stamps[0], atol=1e-9)


def test_the_flight_ends_after_the_trajectory_on_the_estimates_clock(tmp_path, monkeypatch):
    result, steps, _ = fly(tmp_path, monkeypatch, "end", 5, 0.020)
    assert result.exit_code == 0 and result.status.startswith("completed"), result.status
    assert steps["time"].max() == pytest.approx(3.0, abs=STEP)
