"""The estimates an offboard flight steps the core on, whatever carries them: each accepted
estimate kept, as the core sees it (with the attitude and rates known when its position arrived);
NaN, Inf and implausible jumps rejected and counted; a position without velocity differenced."""

from __future__ import annotations

import math
import time
from collections import deque
from dataclasses import dataclass

from slflc import _core
from slflc.core import estimates
from slflc.vehicle import frames

PENDING_ESTIMATES = 64           # estimates kept for the core between two cycles at most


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




class EstimateIntake:
    """The estimate side of an offboard flight (a mixin of :class:`~slflc.vehicle.offboard.OffboardLoop`):
    what a transport decoded, in the core's frames, judged and kept for the core."""

    def init_estimates(self, mocap_velocity_tau: float) -> None:
        self._mocap_time = None  # of the last differenced sample (s)
        self._mocap_velocity = _core.FilteredDifference3()  # the core's filter, started at rest
        self._mocap_velocity.seed((0.0, 0.0, 0.0))
        self._mocap_velocity_tau = mocap_velocity_tau
        self.estimate = Estimate()
        self.pending: deque[EstimateSample] = deque()  # accepted, not yet stepped on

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
        velocity.update(tuple(position), dt, _core.low_pass_blend(dt, self._mocap_velocity_tau))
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

