"""Noise and vibration levels measured on real flights, to bound the simulated vehicle's.

Two of the simulated vehicle's [unmodelled] keys are noise levels a log shows directly:

- ``gyro_vibration`` (rad/s, the frame vibration on the gyro the attitude loop reads): the
  standard deviation of the logged rate gyro about its 0.5 s moving mean, over the airborne
  segments, roll and pitch axes pooled. What is left after the moving mean also holds the
  vehicle's own manoeuvres above about 1 Hz, so it is an upper bound on the vibration.
- ``velocity_noise`` (m/s, white noise on each velocity estimate): the estimate's second
  difference over the airborne segments, var(v[k+1] - 2 v[k] + v[k-1]) = 6 sigma^2 for white
  noise, horizontal axes pooled; the vehicle's jerk adds to it, so this too bounds the noise from
  above.

:func:`bounds` takes the largest of each level over the flights given (the noisiest real vehicle
among them), naming the flight, for ``slflc calibrate --noise-from``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from slflc.core.errors import InputError
from slflc.vehicle.logs import segments as seg
from slflc.vehicle.logs.read import read_flight
from slflc.vehicle.logs.table import FlightTable

#: the moving mean removed from the gyro (s)
GYRO_MEAN_WINDOW_S = 0.5


def _airborne_mask(t: np.ndarray, segments) -> np.ndarray:
    keep = np.zeros(len(t), bool)
    for s in segments:
        keep |= (t >= s.t0) & (t <= s.t1)
    return keep


def gyro_vibration(tab: FlightTable, segments) -> float | None:
    """The roll and pitch gyro's standard deviation about its moving mean, airborne (rad/s)."""
    if tab.gyro is None:
        return None
    t, rates = tab.gyro
    h = float(np.median(np.diff(t)))
    width = max(3, int(round(GYRO_MEAN_WINDOW_S / h)))
    kernel = np.ones(width) / width
    keep = _airborne_mask(t, segments)
    keep[: width // 2], keep[len(t) - width // 2:] = False, False  # the mean's ends are partial
    residual = [rates[:, i] - np.convolve(rates[:, i], kernel, mode="same") for i in (0, 1)]
    pooled = np.concatenate([r[keep] for r in residual])
    pooled = pooled[np.isfinite(pooled)]
    return float(np.sqrt(np.mean(pooled ** 2))) if len(pooled) > 10 else None


def velocity_noise(tab: FlightTable, segments) -> float | None:
    """The horizontal velocity estimate's white-noise level from its second difference (m/s)."""
    f = tab.frame
    t = f["time"].to_numpy(float)
    keep = _airborne_mask(t, segments)[1:-1]
    d2 = []
    for name in ("vx", "vy"):
        v = f[name].to_numpy(float)
        d = (v[2:] - 2.0 * v[1:-1] + v[:-2])[keep]
        d2.append(d[np.isfinite(d)])
    pooled = np.concatenate(d2)
    return float(np.sqrt(np.mean(pooled ** 2) / 6.0)) if len(pooled) > 10 else None


def measure(path) -> dict:
    """One flight's levels: {"log", "airborne_s", "gyro_vibration", "velocity_noise"}; a log
    that is no usable flight raises InputError (its reason)."""
    tab = read_flight(path)
    segments = seg.usable_flight(tab)
    return {"log": str(path), "airborne_s": float(sum(s.duration for s in segments)),
            "gyro_vibration": gyro_vibration(tab, segments),
            "velocity_noise": velocity_noise(tab, segments)}


def bounds(paths) -> tuple[dict, list[dict], list[str]]:
    """The largest level of each key over the flights ``paths`` (key -> (value, log)), every
    flight's levels, and one line for each log left out (why)."""
    levels, skipped = [], []
    for path in paths:
        try:
            levels.append(measure(path))
        except InputError as exc:
            skipped.append(str(exc))
    if not levels:
        raise InputError(f"--noise-from: no usable flight in {len(skipped)} file(s): " + "; ".join(skipped))
    out = {}
    for key in ("gyro_vibration", "velocity_noise"):
        measured = [(m[key], m["log"]) for m in levels if m[key] is not None and math.isfinite(m[key])]
        if measured:
            out[key] = max(measured)
    return out, levels, skipped


def logs_in(paths) -> list[Path]:
    """Files given, and the files inside folders given (sorted), as ``--noise-from`` takes them."""
    out = []
    for p in map(Path, paths):
        out += sorted(q for q in p.iterdir() if q.is_file()) if p.is_dir() else [p]
    return out
