"""One flight table, whatever log it came from.

Every reader (:mod:`.ulog`, :mod:`.dataflash`, :mod:`.slflc_csv`) converts once, here, to the
core's frames (:mod:`slflc.vehicle.frames`: world x north, y west, z up; body FLU; Euler angles
``roll = roll_ned``, ``pitch = -pitch_ned``, ``yaw = -yaw_ned``) and aligns every signal onto
one time base (the attitude command's samples): continuous signals linearly interpolated,
states (armed, landed, mode) held from their last change.

Columns of :attr:`FlightTable.frame` (SI units, rad):
``time`` (s from the log's first sample), ``x y z`` (m), ``vx vy vz`` (m/s, the estimator's),
``roll pitch yaw`` (the attitude the attitude loop flew on), ``nav_roll nav_pitch nav_yaw``
(the attitude of the estimator that gave the velocity, in whose frame the velocity is: the same
as ``roll pitch yaw`` unless the log has both), ``vertical_nav_roll vertical_nav_pitch`` (the
attitude of the estimator that gave ``z vz``, where another than the horizontal velocity's: the
same as ``nav_roll nav_pitch`` unless the log says so), ``roll_cmd pitch_cmd yaw_cmd`` (the attitude
loop's set-point), ``thrust`` (the collective command, 0-1), ``height`` (m above the take-off point where the log
has its own, else NaN), ``climb_check`` (m/s up, an independent climb rate to check the
estimator's against, NaN where absent), ``armed`` (0/1), ``landed`` (0/1, NaN where the log does
not say), ``voltage`` (V, NaN where absent), ``mode`` (text).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from slflc.core.errors import InputError
from slflc.vehicle import frames

SIGNALS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "roll_cmd", "pitch_cmd",
           "yaw_cmd", "thrust")
STATES = ("armed", "landed", "mode")
#: MAV_TYPE values (MAVLink common.xml) and what they are to a multirotor identification
MAV_TYPE_KIND = {1: "fixed-wing", 2: "multirotor", 3: "multirotor", 4: "helicopter",
                 13: "multirotor", 14: "multirotor", 15: "multirotor", 16: "fixed-wing",
                 19: "VTOL", 20: "VTOL", 21: "VTOL", 22: "VTOL", 23: "VTOL", 24: "VTOL",
                 25: "VTOL", 29: "multirotor", 35: "helicopter"}


@dataclass
class FlightTable:
    """A flight log on one time base in the core's frames (see the module's notes)."""

    path: str
    source: str                 # "PX4 ULog", "ArduPilot DataFlash", "slflc CSV"
    estimator: str              # which estimate the position, velocity and attitude are
    frame: pd.DataFrame
    rates: dict                 # signal group -> its logged rate in Hz
    parameters: dict = field(default_factory=dict)
    airframe: dict = field(default_factory=dict)  # kind ("multirotor", "fixed-wing", "VTOL", ...) and its evidence
    #: the rate gyro at its own logged rate, (time (s, the frame's time base), rates (n, 3) in
    #: rad/s about the body's x forward, y left, z up), or None where the log holds none
    gyro: tuple | None = None

    def describe(self) -> str:
        rates = ", ".join(f"{k} {v:.0f} Hz" for k, v in self.rates.items())
        return (f"{self.path}: {self.source}, {self.airframe.get('kind', 'airframe unknown')} "
                f"({self.airframe.get('evidence', 'no airframe parameter')}), estimate from "
                f"{self.estimator}; {rates}")


def rate_hz(t) -> float:
    """The median sample rate of timestamps ``t`` (s)."""
    d = np.diff(np.asarray(t, float))
    d = d[d > 0]
    return float(1.0 / np.median(d)) if d.size else math.nan


def check_time(path, name: str, t) -> np.ndarray:
    """``t`` (s) as floats, refused in one line where it is not finite or goes back."""
    t = np.asarray(t, float)
    if t.size == 0:
        raise InputError(f"{path}: no {name} samples")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{path}: {name} time stamps are not all finite")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        k = int(back[0])
        raise InputError(f"{path}: time goes back in {name} (from {t[k]:.3f} s to {t[k + 1]:.3f} s)")
    return t


def interpolate(base, t, values) -> np.ndarray:
    """Continuous ``values`` sampled at ``t`` on the time base ``base`` (NaN outside ``t``)."""
    t = np.asarray(t, float)
    values = np.asarray(values, float)
    ok = np.isfinite(values)
    if ok.sum() < 2:
        return np.full(len(base), np.nan)
    return np.interp(base, t[ok], values[ok], left=np.nan, right=np.nan)


def hold(base, t, values, before=np.nan):
    """A state sampled at its changes ``t`` on ``base``: the last value at or before each sample."""
    t = np.asarray(t, float)
    values = np.asarray(values, dtype=object)
    k = np.searchsorted(t, base, side="right") - 1
    out = np.empty(len(base), dtype=object)
    out[:] = before
    out[k >= 0] = values[k[k >= 0]]
    return out


def angles_ned_to_core(roll, pitch, yaw):
    """NED/FRD Euler angles (arrays, rad) as the core's (:func:`frames.attitude_ned_to_core`)."""
    return frames.attitude_ned_to_core(np.asarray(roll, float), np.asarray(pitch, float),
                                       np.asarray(yaw, float))


def vectors_ned_to_core(n, e, d):
    """NED vector components (arrays) as the core's world frame (:func:`frames.ned_to_core`)."""
    return frames.ned_to_core((np.asarray(n, float), np.asarray(e, float), np.asarray(d, float)))


def unwrap_like(command, measured):
    """``command`` yaw unwrapped onto the same branch as the unwrapped ``measured`` yaw."""
    m = np.unwrap(np.where(np.isfinite(measured), measured, 0.0))
    c = np.where(np.isfinite(command), command, m)
    return m + np.angle(np.exp(1j * (c - m))), m


def assemble(path, source, estimator, base, columns: dict, rates, parameters, airframe,
             gyro=None) -> FlightTable:
    """The table from signals already on ``base`` (s, absolute); time starts at 0. ``gyro``:
    (times (s, absolute), FRD body rates (n, 3), rad/s) at their own rate, or None."""
    base = np.asarray(base, float)
    frame = pd.DataFrame({"time": base - base[0]})
    for name in SIGNALS:
        frame[name] = np.asarray(columns.get(name, np.full(len(base), np.nan)), float)
    frame["yaw_cmd"], frame["yaw"] = unwrap_like(frame["yaw_cmd"].to_numpy(), frame["yaw"].to_numpy())
    for name in ("roll", "pitch", "yaw"):
        frame[f"nav_{name}"] = np.asarray(columns.get(f"nav_{name}", frame[name].to_numpy()), float)
    frame["nav_yaw"] = unwrap_like(frame["nav_yaw"].to_numpy(), frame["yaw"].to_numpy())[0]
    for name in ("roll", "pitch"):
        frame[f"vertical_nav_{name}"] = np.asarray(columns.get(f"vertical_nav_{name}", frame[f"nav_{name}"].to_numpy()), float)
    for name in ("height", "climb_check"):
        frame[name] = np.asarray(columns.get(name, np.full(len(base), np.nan)), float)
    frame["armed"] = np.asarray(columns.get("armed", np.ones(len(base))), float)
    frame["landed"] = np.asarray(columns.get("landed", np.full(len(base), np.nan)), float)
    frame["voltage"] = np.asarray(columns.get("voltage", np.full(len(base), np.nan)), float)
    frame["mode"] = pd.Series(columns.get("mode", [""] * len(base)), dtype=object).fillna("").astype(str)
    if gyro is not None:
        t, frd = np.asarray(gyro[0], float), np.asarray(gyro[1], float)
        gyro = (t - base[0], frd * np.array([1.0, -1.0, -1.0]))  # FRD to the core's FLU
    return FlightTable(str(path), source, estimator, frame, rates, parameters, airframe, gyro)


#: the simulated airframe (slflc's presets) nearest to a MAV_TYPE
MAV_TYPE_AIRFRAME = {2: "quad_x", 13: "hex_x", 15: "tricopter"}
#: PX4 SYS_AUTOSTART ranges (ROMFS airframes) and the preset nearest to them
AUTOSTART_AIRFRAME = ((4000, 5999, "quad_x"), (6000, 7999, "hex_x"), (10000, 10999, "quad_x"),
                      (11000, 11999, "hex_x"), (14000, 15999, "tricopter"))


def airframe_of_mav_type(mav_type, evidence: str, autostart=None) -> dict:
    kind = MAV_TYPE_KIND.get(int(mav_type), "other") if mav_type is not None and math.isfinite(mav_type) else "unknown"
    preset = MAV_TYPE_AIRFRAME.get(int(mav_type)) if kind == "multirotor" else None
    if autostart is not None:
        preset = next((a for lo, hi, a in AUTOSTART_AIRFRAME if lo <= autostart <= hi), preset)
    return {"kind": kind, "mav_type": int(mav_type) if kind != "unknown" else None, "evidence": evidence,
            "simulated_airframe": preset}
