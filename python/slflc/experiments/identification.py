"""``slflc identify``: a model of the user's own vehicle from a flight log of ``slflc fly``.

Equation-error fits on the offboard part of the log (every number is the log's, at its 100 Hz):

- **Thrust and drag.** Newton along the measured attitude,
  a + g z = (g / h) (1 - r t / 60) u b3 - (c / m) v, with u the normalised thrust sent, b3 the
  body z axis from the measured roll, pitch and yaw, a the difference of the measured velocity,
  t the time since the log's start: linear least squares in g / h (h: the hover thrust the
  vehicle really has), its product with r (the battery's thrust loss per minute) and c / m
  (the linear drag per unit mass). Motion and commands
  alone give thrust and drag per unit mass only, so the mass is the scenario's (or
  ``--mass``), not identified.
- **The attitude response** (output error, through the simulator itself). The logged attitude
  commands and thrust are replayed into the core's ``SimulatedVehicle`` in 4 s windows, each
  started at the logged position, velocity and attitude (a window that crashes or diverges is
  reported and left out), for a grid of ``setpoint_delay`` and
  ``attitude_time_constant`` and then a finer one around the best; the pair whose roll and pitch
  follow the logged ones best (least squares, after 1 s of each window, the replay's attitude
  read through its simulated sensors as the runtime reads the vehicle's) is kept. The
  simulator's own attitude loop, rotors and sensors are in the replay, so what is fitted is what
  the vehicle has beyond them.
- **Vibration in the estimate.** The velocity's deviation from its three-sample moving average,
  beyond what the idealised simulation of the same scenario and law shows (in quadrature):
  ``velocity_noise``.

The
hover thrust goes to ``[flight] hover_thrust`` (what ``slflc sitl`` reports and maps thrust
with, and what ``slflc fly`` should then be given), so ``[vehicle] thrust_model_error`` is 0:
the model's thrust is the one found. The drag goes to ``[vehicle] linear_drag``, unless the log
moves too little to show it (a warning; the scenario's is kept).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slflc.sim import flight
from slflc.scenario import configuration
from slflc.core.errors import InputError
from slflc import _core
from slflc.scenario.files import parse_scenario, scenario_toml
from slflc.core.storage import write_text

if TYPE_CHECKING:
    import pandas as pd

GRAVITY = flight.GRAVITY


@dataclass
class ThrustDrag:
    hover_thrust: float            # the normalised thrust that holds m g (at the log's start)
    drag_per_mass: float           # c / m, 1/s
    thrust_loss_per_minute: float  # the fraction of thrust lost per minute (battery)
    samples: int


@dataclass
class AttitudeResponse:
    time_constant: float  # s
    delay: float          # s
    samples: int


@dataclass
class Identification:
    """What a log shows, and the scenario tables that model it."""

    thrust_drag: ThrustDrag
    attitude: AttitudeResponse       # the [unmodelled] delay and lag the replay fitted
    attitude_rms_error: float        # rad, of the replay with them
    velocity_noise: float
    baseline_velocity_noise: float
    mass: float
    believed_hover_thrust: float
    tables: dict
    warnings: list

    def as_json(self) -> dict:
        return {k: (asdict(v) if hasattr(v, "__dataclass_fields__") else v)
                for k, v in self.__dict__.items()}

    def toml(self) -> str:
        lines = ["# A model of the vehicle that flew the log, from `slflc identify`: merge these",
                 "# tables into a scenario for `slflc simulate` and `slflc sitl`."]
        for table, keys in self.tables.items():
            lines += ["", f"[{table}]"] + [f"{k} = {v!r}" for k, v in keys.items()]
        return "\n".join(lines) + "\n"


#: what each signal the fits read may hold; a row outside it is not a measurement
PLAUSIBLE = {"x": 1e4, "y": 1e4, "z": 1e4, "vx": 100.0, "vy": 100.0, "vz": 100.0,
             "roll": math.pi, "pitch": math.pi, "yaw": 2 * math.pi, "roll_cmd": math.pi,
             "pitch_cmd": math.pi, "yaw_cmd": 2 * math.pi, "thrust_normalised": 1.0}
MIN_ROWS = 200


def _offboard(frame: pd.DataFrame) -> pd.DataFrame:
    """The offboard rows whose every signal is finite and plausible, in time order; a held
    cycle (no fresh estimate: the last step's set-point again, ``controller_dt`` NaN) is no new
    measurement and is left out."""
    active = frame[frame["phase"] == "offboard"] if "phase" in frame else frame
    dt = active["controller_dt"].to_numpy(float) if "controller_dt" in active else np.full(len(active), np.nan)
    if np.isfinite(dt).any():  # a log whose steps carry their dt: its held cycles are NaN
        active = active[np.isfinite(dt)]
    columns = ["time", *PLAUSIBLE]
    values = active[columns].astype(float)
    finite = np.isfinite(values.to_numpy()).all(axis=1)
    plausible = np.all([values[c].abs() <= limit for c, limit in PLAUSIBLE.items()], axis=0)
    active = active[finite & plausible]
    if len(active) < MIN_ROWS:
        raise InputError(f"log: needs at least {MIN_ROWS} offboard cycles with finite, plausible "
                         f"estimates and commands (has {len(active)} of {len(frame)})")
    increasing_time(active["time"].to_numpy(float), rows=np.flatnonzero(frame.index.isin(active.index)))
    return active


def increasing_time(t: np.ndarray, source: str = "log", rows=None) -> np.ndarray:
    """``t`` (s), refused in one line unless it increases from row to row (the offboard rows of
    a log, which `identify` fits and `report` plots); ``rows``: each sample's row in the log
    (0-based), which the message names (1-based), where the samples are a subset of it."""
    steps = np.diff(t)
    if not np.all(steps > 0):
        k = int(np.argmax(~(steps > 0)))
        row = int(rows[k]) + 1 if rows is not None else k + 1
        raise InputError(f"{source}: time must increase from row to row (row {row}: {t[k]:g} s, "
                         f"then {t[k + 1]:g} s)")
    return t


def _body_z(roll, pitch, yaw) -> np.ndarray:
    """World components of the body z axis for R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    return np.stack([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr], axis=1)


def thrust_and_drag(time, velocity, attitude, thrust) -> ThrustDrag:
    """Least squares of a + g z = k u b3 - c' v over the samples (see the module's notes)."""
    t = np.asarray(time, float)
    v = np.asarray(velocity, float)
    dt = np.diff(t)
    a = np.diff(v, axis=0) / dt[:, None]
    vm = 0.5 * (v[1:] + v[:-1])
    b3 = _body_z(*(np.asarray(x, float)[:-1] for x in attitude))
    u = np.asarray(thrust, float)[:-1]
    ok = np.isfinite(a).all(axis=1) & np.isfinite(b3).all(axis=1) & np.isfinite(u) & (dt > 0)
    minutes = (t[:-1] - t[0]) / 60.0
    rows = np.concatenate([np.stack([u[ok] * b3[ok, i], -minutes[ok] * u[ok] * b3[ok, i], -vm[ok, i]],
                                    axis=1) for i in range(3)])
    rhs = np.concatenate([a[ok, 0], a[ok, 1], a[ok, 2] + GRAVITY])
    if ok.sum() < 100 or not np.all(np.isfinite(rows)) or not np.all(np.isfinite(rhs)):
        raise InputError("log: too few finite samples to fit thrust and drag")
    (k, kr, c), *_ = np.linalg.lstsq(rows, rhs, rcond=None)
    if not (k > 0 and math.isfinite(k)):
        raise InputError("log: the thrust does not explain the vertical motion (no hover thrust)")
    return ThrustDrag(hover_thrust=float(GRAVITY / k), drag_per_mass=float(c),
                      thrust_loss_per_minute=float(kr / k), samples=int(ok.sum()))


MIN_SPEED = 0.3  # m/s RMS: below it a log does not show the drag
REPLAY_WINDOW_S = 4.0
REPLAY_SETTLE_S = 1.0


@dataclass
class ReplayError:
    """The replay's mean squared roll and pitch error over the windows that flew, and the windows
    that ended early (crashed or diverged), which are reported and left out."""

    mean_square: float  # rad^2; inf when no window flew
    windows: int
    failed: list        # (window start time in s, the simulator's exit status)


def replay_attitude_error(scenario, law: str, signals: dict, hover_thrust: float,
                          setpoint_delay: float, attitude_time_constant: float) -> ReplayError:
    """The logged commands replayed through the simulated vehicle with the two [unmodelled] keys
    (see the module's notes). Each window starts at the logged position (height above the
    segment's ground), velocity and attitude; a window that crashes or diverges is left out."""
    cfg = configuration.flight_config(scenario, law)
    cfg.unmodelled.setpoint_delay = setpoint_delay
    cfg.unmodelled.attitude_time_constant = attitude_time_constant
    t, (roll_cmd, pitch_cmd), (roll, pitch) = signals["time"], signals["commands"], signals["measured"]
    yaw_cmd, position, u = signals["yaw_cmd"], signals["position"], signals["thrust"]
    velocity, yaw = signals["velocity"], signals["attitude"][2]
    ground = min(0.0, float(np.min(position[:, 2])))  # an EKF origin above the lowest point
    weight = cfg.vehicle.mass * GRAVITY / hover_thrust
    vehicle = _core.SimulatedVehicle(cfg)
    total, count, windows, failed, start = 0.0, 0, 0, [], 0
    while start < len(t) - 2:
        end = int(np.searchsorted(t, t[start] + REPLAY_WINDOW_S))
        p = position[start]
        vehicle.place_at((p[0], p[1], p[2] - ground), tuple(velocity[start]), roll[start],
                         pitch[start], yaw[start])
        windows += 1
        errors = []
        for k in range(start, min(end, len(t) - 1)):
            command = _core.AttitudeThrustCommand(roll_cmd[k], pitch_cmd[k], yaw_cmd[k], u[k] * weight)
            if not vehicle.advance(command, t[k + 1] - t[k]):
                failed.append((float(t[start]), vehicle.exit_status))
                errors = []
                break
            if t[k + 1] - t[start] >= REPLAY_SETTLE_S:
                e = vehicle.estimate()  # as the runtime reads it: through the simulated sensors
                errors.append((e.roll - roll[k + 1]) ** 2 + (e.pitch - pitch[k + 1]) ** 2)
        total += float(np.sum(errors))
        count += len(errors)
        start = end
    return ReplayError(total / count / 2 if count else math.inf, windows, failed)


def fit_attitude(scenario, law: str, signals: dict, hover_thrust: float) -> tuple[float, float, float, ReplayError]:
    """(setpoint_delay, attitude_time_constant, rms error in rad, the best replay) by replay: a
    coarse grid, then a finer one around its best."""
    def err(d, tau):
        return replay_attitude_error(scenario, law, signals, hover_thrust, d, tau)

    grid = [(d, tau) for d in np.arange(0.0, 0.121, 0.01) for tau in np.arange(0.0, 0.241, 0.03)]
    best = min(grid, key=lambda p: err(*p).mean_square)
    fine = [(d, tau) for d in np.arange(max(0.0, best[0] - 0.01), best[0] + 0.0101, 0.0025)
            for tau in np.arange(max(0.0, best[1] - 0.03), best[1] + 0.0301, 0.0075)]
    scored = [(err(d, tau), d, tau) for d, tau in fine]
    r, d, tau = min(scored, key=lambda s: s[0].mean_square)
    return float(d), float(tau), float(math.sqrt(r.mean_square)), r


def velocity_noise(velocity) -> float:
    """Standard deviation of the velocity about its centred three-sample average, per axis
    (white noise of sigma shows as sigma sqrt(2/3))."""
    v = np.asarray(velocity, float)
    dev = v[1:-1] - (v[:-2] + v[1:-1] + v[2:]) / 3.0
    return float(np.sqrt(np.nanmean(dev ** 2) * 1.5))


def _signals(source) -> dict:
    """time, velocity (N x 3), attitude (roll, pitch, yaw), commands (roll, pitch), thrust."""
    import pandas as pd  # here: `slflc --help` need not import pandas

    if isinstance(source, pd.DataFrame):
        f = _offboard(source)
        col = lambda name: f[name].to_numpy(float)  # noqa: E731
        return {"time": col("time"), "velocity": np.stack([col("vx"), col("vy"), col("vz")], axis=1),
                "position": np.stack([col("x"), col("y"), col("z")], axis=1),
                "attitude": (col("roll"), col("pitch"), col("yaw")),
                "commands": (col("roll_cmd"), col("pitch_cmd")), "measured": (col("roll"), col("pitch")),
                "yaw_cmd": col("yaw_cmd"), "thrust": col("thrust_normalised")}
    r = source  # a Response of the in-process simulation: its estimate, as a log would hold it
    sig = {name: r.signal(name) for name in ("vx_est", "vy_est", "vz_est", "roll", "pitch", "yaw",
                                              "roll_cmd", "pitch_cmd")}
    return {"time": r.time, "velocity": np.stack([sig["vx_est"], sig["vy_est"], sig["vz_est"]], axis=1),
            "commands": (sig["roll_cmd"], sig["pitch_cmd"]), "measured": (sig["roll"], sig["pitch"])}


def identify(frame: pd.DataFrame, scenario, law: str, mass: float | None = None) -> Identification:
    """Fit a log (see the module's notes) against the idealised simulation of ``scenario``.

    Parameters
    ----------
    frame : pandas.DataFrame
        The log (:func:`slflc.vehicle.flight_log.read_log`).
    scenario : slflc.scenario.schema.Scenario
        The scenario the log flew: its trajectory and law give the idealised baseline, its
        [flight] hover_thrust what the runtime believed.
    law : str
        The law the log flew.
    mass : float, optional
        The vehicle's mass in kg; default: the scenario's.

    Returns
    -------
    Identification
    """
    measured = _signals(frame)
    td = thrust_and_drag(measured["time"], measured["velocity"], measured["attitude"],
                         measured["thrust"])
    noise = velocity_noise(measured["velocity"])
    ideal = _idealised(scenario, float(measured["time"][-1] - measured["time"][0]))
    base_noise = velocity_noise(_signals(flight.simulate(ideal, law))["velocity"])
    delay, lag, rms, replay = fit_attitude(ideal, law, measured, td.hover_thrust)
    if not math.isfinite(rms):
        why = f" (first: {replay.failed[0][1]})" if replay.failed else ""
        raise InputError("log: replaying its commands through the simulator did not follow the "
                         f"logged attitude in any window at any delay and lag{why}")
    att = AttitudeResponse(time_constant=lag, delay=delay, samples=len(measured["time"]))
    warnings = []
    if replay.failed:
        t0, why = replay.failed[0]
        warnings.append(f"replay: {len(replay.failed)} of {replay.windows} windows ended early and "
                        f"were left out (the first, from t = {t0:.1f} s: {why})")
    mass = float(scenario.vehicle.mass if mass is None else mass)
    drag = _linear_drag(td, measured, scenario, mass, warnings)
    tables = {
        # the hover thrust found is the vehicle's thrust model: none left in thrust_model_error
        "vehicle": {"mass": mass, "linear_drag": round(min(5.0, max(0.0, drag)), 5),
                    "thrust_model_error": 0.0},
        "flight": {"hover_thrust": round(td.hover_thrust, 5)},
        "unmodelled": {
            "setpoint_delay": round(delay, 5),
            "attitude_time_constant": round(lag, 5),
            "velocity_noise": round(math.sqrt(max(0.0, noise ** 2 - base_noise ** 2)), 5),
            "thrust_loss_per_minute": round(min(0.2, max(0.0, td.thrust_loss_per_minute)), 5),
        },
    }
    believed = float(scenario.flight.hover_thrust)
    return Identification(td, att, rms, noise, base_noise, mass, believed, tables, warnings)


def _idealised(scenario, duration: float):
    """``scenario`` on the idealised vehicle, as long as the log (5 s at least)."""
    data = scenario.model_dump(exclude_unset=True)
    data.pop("unmodelled", None)
    data["vehicle_model"] = "ideal"
    data["duration"] = max(5.0, min(duration, scenario.duration))
    return parse_scenario(data, "baseline")


def _linear_drag(td, measured: dict, scenario, mass: float, warnings: list) -> float:
    """The fitted drag (N s/m), or the scenario's where the log moves too little to find it."""
    speed = float(np.sqrt(np.mean(np.sum(measured["velocity"] ** 2, axis=1))))
    if td.drag_per_mass < 0 or speed < MIN_SPEED:
        warnings.append(f"the log moves too little to find the drag (RMS speed {speed:.2f} m/s, "
                        f"fitted {td.drag_per_mass:.3f} /s per kg): linear_drag kept at the "
                        f"scenario's {scenario.vehicle.linear_drag:g}")
        return scenario.vehicle.linear_drag
    return td.drag_per_mass * mass


def identified_scenario(result: Identification, scenario):
    """``scenario`` with the identified tables merged in (validated: it loads and flies)."""
    data = scenario.model_dump(exclude_unset=True)
    data["vehicle_model"] = "ideal"
    for table, keys in result.tables.items():
        data[table] = {**data.get(table, {}), **keys}
    return parse_scenario(data, "identified")


def write(result: Identification, scenario, out_dir: Path) -> Path:
    """DIR/scenario.toml (``scenario`` with the identified tables: `slflc simulate` and `slflc
    sitl` fly it), DIR/vehicle.toml (the tables alone) and DIR/identification.json (every fit).
    Returns the scenario's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    model = identified_scenario(result, scenario)
    path = out_dir / "scenario.toml"
    write_text(path, scenario_toml(model.model_dump(exclude_unset=True),
                                   "The scenario the log flew, with the vehicle `slflc identify` found."))
    write_text(out_dir / "vehicle.toml", result.toml())
    write_text(out_dir / "identification.json", json.dumps(result.as_json(), indent=2, allow_nan=False))
    return path
