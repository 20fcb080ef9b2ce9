"""Airborne segments of a flight table, and the one-line refusal of a log without a usable flight.

A sample is airborne where the vehicle is armed, the land detector (where the log has one) says
not landed, the collective command is at least :data:`MIN_THRUST` and the height above the
take-off point (the median height of the armed samples before the first such throttle) is over
:data:`MIN_HEIGHT`. Runs shorter than :data:`MIN_RUN_S` are dropped; :data:`TRIM_S` is cut from
each end (take-off and touch-down are not the hover the model describes); tilts past
:data:`MAX_TILT` end a segment (a flip or crash).

Refused, in this order: a log of a fixed-wing, VTOL, helicopter or other airframe; a log never
armed; an estimate that diverged (non-finite, faster than :data:`MAX_SPEED`, or the vertical
velocity more than :data:`MAX_CLIMB_DISAGREEMENT` from the log's independent climb rate for
1 s) before :data:`MIN_AIRBORNE_S` of flight; less than :data:`MIN_AIRBORNE_S` airborne.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slflc.core.errors import InputError
from slflc.vehicle.logs.table import FlightTable

MIN_THRUST = 0.3               # the README's "CTUN throttle output >= 30 %"
MIN_HEIGHT = 0.5               # m above the take-off point
MIN_RUN_S = 3.0
TRIM_S = 1.0
MAX_TILT = np.radians(60.0)
MAX_SPEED = 30.0               # m/s: beyond it a multirotor's estimate has diverged
MAX_CLIMB_DISAGREEMENT = 5.0   # m/s, sustained for 1 s
MIN_AIRBORNE_S = 20.0


@dataclass
class Segment:
    start: int       # row index, inclusive
    stop: int        # row index, exclusive
    t0: float
    t1: float
    ground: float    # z of the take-off point (m, core frame)
    modes: list

    @property
    def duration(self) -> float:
        return self.t1 - self.t0


def _runs(mask):
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return list(zip(edges[::2], edges[1::2]))


def divergence(tab: FlightTable):
    """(row, text) of the first sample where the estimate diverged, or None: armed and faster
    than MAX_SPEED, or its vertical velocity off the independent climb rate by more than
    MAX_CLIMB_DISAGREEMENT for 1 s (the text gives the worst sample of that second on)."""
    f = tab.frame
    t = f["time"].to_numpy()
    v = f[["vx", "vy", "vz"]].to_numpy()
    armed = f["armed"].to_numpy() > 0
    speed = np.linalg.norm(v, axis=1)
    fast = armed & np.isfinite(speed) & (speed > MAX_SPEED)
    check = f["climb_check"].to_numpy()
    gap = np.abs(f["vz"].to_numpy() - check)
    off = armed & np.isfinite(gap) & (gap > MAX_CLIMB_DISAGREEMENT)
    dt = np.median(np.diff(t)) if len(t) > 1 else 1.0
    first = None
    for a, b in _runs(off):
        if (b - a) * dt >= 1.0:
            worst = a + int(np.argmax(gap[a:b]))
            first = (a, f"vz {f['vz'].iloc[worst]:.1f} m/s at t = {t[worst]:.1f} s where the "
                        f"barometer climbs {check[worst]:.1f} m/s")
            break
    if fast.any() and (first is None or np.argmax(fast) < first[0]):
        k = int(np.argmax(fast))
        first = (k, f"speed {speed[k]:.1f} m/s")
    if first is None:
        return None
    k, what = first
    return k, f"EKF velocity diverged at t = {t[k]:.1f} s ({what}; estimator: {tab.estimator})"


def airborne(tab: FlightTable, upto: int | None = None) -> list[Segment]:
    """The airborne segments of ``tab`` (see the module's notes), before row ``upto``."""
    f = tab.frame
    t = f["time"].to_numpy()
    n = len(t) if upto is None else upto
    armed = f["armed"].to_numpy()[:n] > 0
    thrust = np.nan_to_num(f["thrust"].to_numpy()[:n])
    landed = f["landed"].to_numpy()[:n]
    height = f["height"].to_numpy()[:n]
    z = f["z"].to_numpy()[:n]
    if np.isfinite(height).sum() > 0.5 * n:
        ground_z = None
    else:
        first = np.flatnonzero(armed & (thrust >= MIN_THRUST))
        before = z[: first[0]] if first.size else z
        before = before[np.isfinite(before)]
        ground_z = float(np.median(before[-50:])) if before.size else float(np.nanmin(z))
        height = z - ground_z
    tilt = np.arccos(np.clip(np.cos(f["roll"].to_numpy()[:n]) * np.cos(f["pitch"].to_numpy()[:n]), -1, 1))
    up = armed & (thrust >= MIN_THRUST) & (np.nan_to_num(height) > MIN_HEIGHT) & ~(landed == 1) & (tilt < MAX_TILT)
    finite = np.all(np.isfinite(f[["vx", "vy", "vz", "roll", "pitch", "yaw", "roll_cmd", "pitch_cmd", "thrust"]].to_numpy()[:n]), axis=1)
    up &= finite
    segments = []
    for a, b in _runs(up):
        ta, tb = t[a] + TRIM_S, t[b - 1] - TRIM_S
        if tb - ta < MIN_RUN_S:
            continue
        a2, b2 = int(np.searchsorted(t, ta)), int(np.searchsorted(t, tb, side="right"))
        g = ground_z if ground_z is not None else float(np.nanmedian(z[a:b] - height[a:b]))
        modes = sorted(set(f["mode"].iloc[a2:b2]))
        segments.append(Segment(a2, b2, float(t[a2]), float(t[b2 - 1]), g, modes))
    return segments


def usable_flight(tab: FlightTable) -> list[Segment]:
    """The airborne segments of ``tab``; a log without a usable flight is an InputError naming
    what it is (see the module's notes)."""
    kind = tab.airframe.get("kind", "unknown")
    if kind not in ("multirotor", "unknown"):
        raise InputError(f"{tab.path}: a log of a {kind} ({tab.airframe.get('evidence', '')}), not a "
                         "multirotor: slflc identifies multirotors only")
    f = tab.frame
    if not (f["armed"].to_numpy() > 0).any():
        raise InputError(f"{tab.path}: never armed ({f['time'].iloc[-1]:.0f} s of log on the ground): "
                         "not a flight")
    div = divergence(tab)
    segments = airborne(tab, div[0] if div else None)
    total = sum(s.duration for s in segments)
    if div and total < MIN_AIRBORNE_S:
        raise InputError(f"{tab.path}: {div[1]}, with {total:.1f} s of flight before it")
    if total < MIN_AIRBORNE_S:
        raw = airborne_seconds(tab)
        raise InputError(f"{tab.path}: airborne {raw:.1f} s, needs {MIN_AIRBORNE_S:.0f} s")
    return segments


def airborne_seconds(tab: FlightTable) -> float:
    """Seconds airborne: armed and not landed where the log has a land detector, else by the
    throttle-and-height test alone (no trimming, no minimum run)."""
    f = tab.frame
    t = f["time"].to_numpy()
    dt = np.diff(t, append=t[-1])
    armed = f["armed"].to_numpy() > 0
    thrust = np.nan_to_num(f["thrust"].to_numpy())
    landed = f["landed"].to_numpy()
    height = f["height"].to_numpy()
    if not np.isfinite(height).sum() > 0.5 * len(t):
        z = f["z"].to_numpy()
        first = np.flatnonzero(armed & (thrust >= MIN_THRUST))
        before = z[: first[0]] if first.size else z
        before = before[np.isfinite(before)]
        height = z - (np.median(before[-50:]) if before.size else np.nanmin(z))
    if np.isfinite(landed).any():  # the land detector says it
        return float(np.sum(dt[armed & (landed == 0)]))
    up = armed & (thrust >= MIN_THRUST) & (np.nan_to_num(height) > MIN_HEIGHT)
    return float(np.sum(dt[up]))
