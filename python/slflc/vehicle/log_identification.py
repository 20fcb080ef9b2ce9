"""``slflc identify`` on a real autopilot's log: segment, fit the multirotor model on the first
part of each flight, and report it on the held-out rest beside two baselines.

Held out: the last ``holdout`` of the airborne time (in time order, across segments). Reported
per axis, as variance accounted for (VAF = 1 - var(y - y_hat) / var(y)) and NRMSE
(rms(y - y_hat) / std(y)):

- **attitude** (roll, pitch) over each held-out stretch, predicted from the logged commands
  alone (started at the measured attitude), beside "attitude unchanged" (its value at the
  stretch's start) and "attitude = command" (the double integrator's attitude);
- **velocity change** over :data:`multirotor_model.HORIZON_S` windows from every held-out
  sample (but those where the collective command saturates), predicted from the velocity at
  the window's start with the logged thrust and the attitude predicted from the logged commands
  (``model``: the attitude model's response to the commands, shifted to the measured attitude at
  the window's start, the shift decaying by the disturbance's correlation time) or the measured
  attitude (``model_measured_attitude``), both with the wind's change (the residual of the
  window that ends where this one starts, times its persistence fitted on the training part:
  :func:`multirotor_model.fit_wind_change`; ``model_measured_attitude_constant_wind`` without
  it), beside "velocity unchanged" (dv = 0) and "a double integrator
  on the commanded attitude and the mean thrust" (dv = integral of (T b3(command) - g e_z), T =
  g / mean(cos roll cos pitch) over the training part).

Two diagnostics say where a miss is the log's rather than the fit's, each with its warning:
the velocity change scored on the training part itself (``validation.in_sample``: what thrust,
drag and wind can explain of the log's velocity at all), and the gain the held-out attitude
shows on its command (``validation.held_out_gain``: whether the vehicle still followed its
commands as in training).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from slflc.core.errors import InputError
from slflc.report.flight_report import Report
from slflc import _core
from slflc.scenario import checks, configuration
from slflc.scenario.files import parse_scenario, scenario_toml, with_airframe
from slflc.sim import flight
from slflc.vehicle import multirotor_model as mm
from slflc.vehicle.logs import segments as seg
from slflc.vehicle.logs.table import FlightTable
from slflc.core.storage import save_figure, write_text

MIN_PIECE_S = 3.0
AXES = ("x", "y", "z")


def split(tab: FlightTable, segments, holdout: float):
    """(training, held-out) lists of index arrays: the last ``holdout`` of the airborne time held out."""
    t = tab.frame["time"].to_numpy()
    total = sum(s.duration for s in segments)
    budget = (1.0 - holdout) * total
    train, test = [], []
    for s in segments:
        idx = np.arange(s.start, s.stop)
        if budget >= s.duration:
            train.append(idx)
        elif budget <= 0:
            test.append(idx)
        else:
            cut = np.searchsorted(t[idx], s.t0 + budget)
            train.append(idx[:cut]), test.append(idx[cut:])
        budget -= s.duration
    keep = lambda pieces: [p for p in pieces if len(p) > 2 and t[p[-1]] - t[p[0]] >= MIN_PIECE_S]  # noqa: E731
    return keep(train), keep(test)


def vaf(y, y_hat) -> float:
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    var = np.var(y)
    return float(1.0 - np.var(y - y_hat) / var) if var > 0 else math.nan


def nrmse(y, y_hat) -> float:
    y, y_hat = np.asarray(y, float), np.asarray(y_hat, float)
    sd = np.std(y)
    return float(np.sqrt(np.mean((y - y_hat) ** 2)) / sd) if sd > 0 else math.nan


def score(y, predictions: dict) -> dict:
    return {name: {"vaf": vaf(y, p), "nrmse": nrmse(y, p)} for name, p in predictions.items()}


def simulate_attitude(axis: mm.AttitudeAxis, t_piece, c_piece, t, y0):
    """The attitude on samples ``t`` from the piece's command (delayed, through the lag, with
    gain and bias), started at ``y0``."""
    h = float(np.median(np.diff(t_piece)))
    u = axis.gain * np.interp(t - axis.delay, t_piece, c_piece) + axis.bias
    b, a = mm.first_order_filter(h, axis.time_constant)
    return signal.lfilter(b, a, u, zi=[y0 - b[0] * u[0]])[0]


@dataclass
class _Logged:
    """A flight table's columns as the fits and the validation read them."""

    t: np.ndarray
    v: np.ndarray                  # velocity (n, 3)
    att: dict                      # roll, pitch, yaw
    nav: tuple                     # roll, pitch, yaw of the velocity's frame, roll and pitch of vz's
    cmd: dict                      # roll and pitch commands
    u: np.ndarray                  # thrust

    @classmethod
    def of(cls, tab: FlightTable) -> "_Logged":
        col = lambda n: tab.frame[n].to_numpy(float)  # noqa: E731
        return cls(t=col("time"), v=np.stack([col("vx"), col("vy"), col("vz")], axis=1),
                   att={n: col(n) for n in ("roll", "pitch", "yaw")},
                   nav=(col("nav_roll"), col("nav_pitch"), col("nav_yaw"), col("vertical_nav_roll"),
                        col("vertical_nav_pitch")),
                   cmd={"roll": col("roll_cmd"), "pitch": col("pitch_cmd")}, u=col("thrust"))


def identify_log(tab: FlightTable, holdout: float = 0.3, seed: int = 1) -> dict:
    """The model and its held-out validation (see the module's notes), as a JSON-ready dict."""
    if not 0.05 <= holdout <= 0.8:
        raise InputError(f"--holdout must be in [0.05, 0.8] (got {holdout:g})")
    segments = seg.usable_flight(tab)
    train, test = split(tab, segments, holdout)
    if not train or not test:
        raise InputError(f"{tab.path}: too little flight to hold {holdout:.0%} of it out")
    d = _Logged.of(tab)
    t = d.t
    t0 = float(t[segments[0].start])
    rng = np.random.default_rng(seed)
    attitude = {name: mm.fit_attitude_axis(t, d.cmd[name], d.att[name], train, rng)
                for name in ("roll", "pitch")}
    tdw = mm.fit_thrust_drag_wind(t, d.v, d.nav, d.u, train, t0, rng)
    tr = np.concatenate(train)
    noise = mm.estimate_noise(t[tr], d.v[tr], tuple(a[tr] for a in d.nav), d.u[tr], tdw, t0)
    wind = mm.fit_wind_change(tdw, t, d.v, d.nav, d.u, train, t0, rng)

    validation = {"holdout": holdout, "horizon_s": mm.HORIZON_S, "attitude": {}, "velocity_change": {}}
    series = {"time": np.concatenate([t[p] for p in test])}  # held out, for the figures
    _validate_attitude(d, attitude, test, validation, series)
    _validate_velocity_change(d, attitude, tdw, wind, t0, tr, test, validation, series)
    validation["in_sample"] = _in_sample(d, attitude, tdw, wind, t0, tr, train)
    return {
        "log": tab.path, "source": tab.source, "estimator": tab.estimator, "rates_hz": tab.rates,
        "airframe": tab.airframe,
        "thrust_curve": {k: tab.parameters[k] for k in ("MOT_THST_EXPO", "THR_MDL_FAC", "MOT_THST_HOVER",
                                                          "MPC_THR_HOVER", "THR_MID") if k in tab.parameters},
        "segments": [{"t0": s.t0, "t1": s.t1, "ground_z": s.ground, "modes": s.modes} for s in segments],
        "airborne_s": sum(s.duration for s in segments),
        "training_s": float(sum(t[p[-1]] - t[p[0]] for p in train)),
        "held_out_s": float(sum(t[p[-1]] - t[p[0]] for p in test)),
        "attitude": {k: asdict(a) for k, a in attitude.items()},
        "thrust_drag_wind": asdict(tdw), "wind_change": wind, "estimate_noise": asdict(noise),
        "validation": validation, "warnings": held_out_warnings(validation, {k: asdict(a) for k, a in attitude.items()}),
        "_series": series,
    }


def _validate_attitude(d: _Logged, attitude: dict, test: list, validation: dict, series: dict) -> None:
    """The attitude model over each held-out stretch, beside "unchanged" and "the command"; and
    the gain that the held-out stretch itself shows (:func:`held_out_gain`)."""
    for name in ("roll", "pitch"):
        y, pm, pu, pc = [], [], [], []
        for p in test:
            logged = d.att[name][p]
            y.append(logged)
            pm.append(simulate_attitude(attitude[name], d.t[p], d.cmd[name][p], d.t[p], logged[0]))
            pu.append(np.full(len(p), logged[0]))
            pc.append(d.cmd[name][p])
        series[name] = {"logged": np.concatenate(y), "model": np.concatenate(pm), "command": np.concatenate(pc)}
        validation["attitude"][name] = score(np.concatenate(y), {
            "model": np.concatenate(pm), "unchanged": np.concatenate(pu), "command": np.concatenate(pc)})
        gain = held_out_gain(attitude[name], d.t, d.cmd[name], d.att[name], test)
        validation.setdefault("held_out_gain", {})[name] = gain if math.isfinite(gain) else None  # JSON: no NaN


def held_out_gain(axis: mm.AttitudeAxis, t, command, measured, pieces) -> float:
    """The gain K that the pieces themselves show for the fitted delay and lag (least squares of
    the attitude on the lagged command with a bias, after each piece's first
    :data:`multirotor_model.SETTLE_S`). A diagnostic, used by no prediction: held out, it says
    whether the vehicle still followed its commands as it did in training."""
    s, y = [], []
    for p in pieces:
        keep = (t[p] - t[p][0]) >= mm.SETTLE_S
        s.append(mm.respond(t[p], command[p], axis.delay, axis.time_constant)[keep]), y.append(measured[p][keep])
    s, y = np.concatenate(s), np.concatenate(y)
    return float(np.polyfit(s, y, 1)[0]) if len(s) > 2 and np.var(s) > 0 else math.nan


def _in_sample(d: _Logged, attitude: dict, tdw, wind: dict, t0: float, tr, train: list) -> dict:
    """The velocity change on the training part itself, the model fed the measured attitude (its
    VAF and NRMSE per axis): what thrust, drag and wind can explain of the log's velocity at all.
    Where it is low even in sample, the log's velocity is not what its thrust and attitude drive."""
    found = {"velocity_change": {}}
    _validate_velocity_change(d, attitude, tdw, wind, t0, tr, train, found, {})
    return {"velocity_change": {a: found["velocity_change"][a]["model_measured_attitude"] for a in AXES}}


def _validate_velocity_change(d: _Logged, attitude: dict, tdw, wind: dict, t0: float, tr: np.ndarray,
                              test: list, validation: dict, series: dict) -> None:
    """The velocity change over the horizon in held-out windows: the model from the commands and
    from the measured attitude (with the wind's change; and from the measured attitude without
    it), beside "unchanged" and a double integrator of the commands."""
    thrust_mean = mm.GRAVITY / np.mean(np.cos(d.nav[0][tr]) * np.cos(d.nav[1][tr]))
    parts, all_windows = [], 0
    for p in test:
        all_windows += len(mm.windows(d.t[p])[0])
        found = _piece_predictions(d, p, attitude, tdw, wind, t0, thrust_mean)
        if found is not None:
            parts.append(found)
    tw, dv, pm, pmm, pmc, pdi = (np.concatenate(x) for x in zip(*parts))
    validation["velocity_change_windows"] = len(dv)
    validation["velocity_change_windows_saturated"] = all_windows - len(dv)
    series["window_time"] = tw
    for i, axis in enumerate(AXES):
        series[f"dv{axis}"] = {"logged": dv[:, i], "model": pm[:, i], "model_measured_attitude": pmm[:, i],
                               "double_integrator": pdi[:, i]}
        validation["velocity_change"][axis] = score(dv[:, i], {
            "model": pm[:, i], "model_measured_attitude": pmm[:, i],
            "model_measured_attitude_constant_wind": pmc[:, i], "unchanged": np.zeros(len(dv)),
            "double_integrator": pdi[:, i]})


def _piece_predictions(d: _Logged, p, attitude: dict, tdw, wind: dict, t0: float, thrust_mean: float):
    """(window start times, dv, the model's from the commands, from the measured attitude, from
    the measured attitude with a constant wind, the double integrator's) over the windows of the
    held-out piece ``p``, or None where it has none."""
    nav, cmd = d.nav, d.cmd
    tp, vp, up = d.t[p], d.v[p], d.u[p]
    s, e = mm.windows(tp, u=up)
    if len(s) == 0:
        return None
    yawp = nav[2][p]
    # the attitude the model predicts from the commands over the whole stretch, its offset from
    # the measured one at a window's start (the disturbance that the attitude shows but the
    # command does not) decaying over the window by its correlation time
    free = [simulate_attitude(attitude[n], tp, cmd[n][p], tp, d.att[n][p][0]) for n in ("roll", "pitch")]
    memory = [attitude[n].disturbance_time for n in ("roll", "pitch")]

    def from_commands(a, b):
        """Roll and pitch predicted from the commands, in the velocity's frames."""
        w = [np.exp(-(tp[a:b + 1] - tp[a]) / m) if np.isfinite(m) else 1.0 for m in memory]
        r, q = (free[k][a:b + 1] + w[k] * (nav[k][p][a] - free[k][a]) for k in (0, 1))
        rz, qz = (free[k][a:b + 1] + w[k] * (nav[k + 3][p][a] - free[k][a]) for k in (0, 1))
        return r, q, yawp[a:b + 1], rz, qz

    measured = lambda a, b: tuple(x[p][a:b + 1] for x in nav)  # noqa: E731
    dv = vp[e] - vp[s]
    pmc = mm.predict_velocity_change(tdw, tp, vp, measured, up, t0, s, e)
    # the wind's change: the model's residual over the horizon before the window (the velocity
    # measured up to the window's start), persisting by the factor fitted on training
    j, ok = mm.preceding(tp, s, up)
    before = mm.window_residuals(tdw, tp, vp, measured, up, t0, j, s)
    change = np.nan_to_num(np.where(ok[:, None], np.asarray(wind["persistence"]) * before, 0.0))
    pm = mm.predict_velocity_change(tdw, tp, vp, from_commands, up, t0, s, e) + change
    acc = thrust_mean * mm.body_z(cmd["roll"][p], cmd["pitch"][p], yawp) - np.array([0.0, 0.0, mm.GRAVITY])
    cum = mm._cumulative(tp, acc)
    return tp[s], dv, pm, pmc + change, pmc, cum[e] - cum[s]


BASELINES = {"attitude": ("unchanged", "command"), "velocity_change": ("unchanged", "double_integrator")}
#: below it (VAF, in sample) thrust, drag and wind do not explain the log's velocity change
EXPLAINED = 0.5
#: held-out gain over the fitted one below it: the vehicle followed its commands otherwise than
#: in training (another mode, load or authority), which no fit on the training part can know
GAIN_CHANGE = 0.6


def held_out_warnings(validation: dict, attitude: dict | None = None) -> list[str]:
    """One warning for each held-out signal on which the model does not beat a baseline; one
    where even in sample the velocity change is not explained (:data:`EXPLAINED`); one where the
    held-out attitude followed its command with a gain changed from the fitted one
    (:data:`GAIN_CHANGE`)."""
    warnings = []
    for group, axes in (("attitude", ("roll", "pitch")), ("velocity_change", AXES)):
        baselines = BASELINES[group]
        for a in axes:
            r = validation[group][a]
            beaten = [b for b in baselines if not r["model"]["vaf"] > r[b]["vaf"]]
            if beaten:
                warnings.append(f"held out: the model does not beat {' and '.join(beaten)} on {group} "
                                f"{a} (VAF {r['model']['vaf']:.2f} against "
                                + ", ".join(f"{r[b]['vaf']:.2f}" for b in beaten) + ")")
    unexplained = {a: r["vaf"] for a, r in validation.get("in_sample", {}).get("velocity_change", {}).items()
                   if not r["vaf"] >= EXPLAINED}
    if unexplained:
        warnings.append("in sample: thrust, drag and wind fed the measured attitude explain only VAF "
                        + ", ".join(f"{v:.2f} ({a})" for a, v in unexplained.items())
                        + " of the velocity change on the training part itself: the log's velocity "
                        "there is not what its thrust and attitude drive (an estimate without its "
                        "aiding, or in another frame than its attitude)")
    for a, axis in (attitude or {}).items():
        held = validation.get("held_out_gain", {}).get(a)
        if held is not None and axis["gain"] > 0 and held < GAIN_CHANGE * axis["gain"]:
            warnings.append(f"held out: {a} followed its command with gain {held:.2f} against the "
                            f"{axis['gain']:.2f} fitted on training: the vehicle responded otherwise "
                            "than in training (another mode, load or authority)")
    return warnings


SIM_WINDOW_S = 4.0


def simulator_attitude_response(scenario, seed: int = 7) -> dict:
    """The simulated vehicle's own attitude response (its attitude loop, rotors and sensors),
    fitted by the same delay + lag fit as a log: random roll and pitch steps (+-0.1 rad, every
    0.3-1.5 s) at hover thrust, read through its sensors at 50 Hz in 4 s windows from rest."""

    cfg = configuration.flight_config(scenario, "flc")
    vehicle = _core.SimulatedVehicle(cfg)
    rng = np.random.default_rng(seed)
    h, weight = 0.02, cfg.vehicle.mass * mm.GRAVITY
    t, rc, pc, r, p, pieces = [], [], [], [], [], []
    clock = 0.0
    for _ in range(12):
        vehicle.place_at_rest(0.0, 0.0, 5.0)
        start = len(t)
        roll = pitch = 0.0
        next_step = 0.0
        for k in range(int(SIM_WINDOW_S / h)):
            if k * h >= next_step:
                roll, pitch = rng.uniform(-0.1, 0.1, 2)
                next_step = k * h + rng.uniform(0.3, 1.5)
            if not vehicle.advance(_core.AttitudeThrustCommand(roll, pitch, 0.0, weight), h):
                break
            e = vehicle.estimate()
            t.append(clock), rc.append(roll), pc.append(pitch), r.append(e.roll), p.append(e.pitch)
            clock += h
        clock += 1.0
        pieces.append(np.arange(start, len(t)))
    t = np.asarray(t)
    fits = {name: mm.fit_attitude_axis(t, np.asarray(c), np.asarray(y), pieces, rng)
            for name, c, y in (("roll", rc, r), ("pitch", pc, p))}
    return {k: {"delay": a.delay, "time_constant": a.time_constant, "total_lag": a.total_lag}
            for k, a in fits.items()}


def scenario_tables(result: dict, scenario, mass: float | None) -> tuple[dict, list]:
    """The scenario tables of the identified vehicle, and warnings: the hover thrust, the drag,
    the battery's loss and the estimate's noise as fitted; the attitude's delay and lag beyond
    what the simulated vehicle's own loop already has (:func:`simulator_attitude_response`)."""
    warnings = []
    airframe = result["airframe"].get("simulated_airframe")
    if airframe:

        scenario = with_airframe(scenario, airframe, "the log's airframe")
    if mass is None:
        mass = float(scenario.vehicle.mass)
        warnings.append(f"mass: logs do not hold it; the scenario's {mass:g} kg is used (give --mass)")
    own = simulator_attitude_response(scenario)
    result["simulator_attitude_response"] = own
    att = result["attitude"]
    delay = np.mean([att[a]["delay"] - own[a]["delay"] for a in ("roll", "pitch")])
    lag = np.mean([att[a]["time_constant"] - own[a]["time_constant"] for a in ("roll", "pitch")])
    total = np.mean([att[a]["total_lag"] for a in ("roll", "pitch")])
    own_total = np.mean([own[a]["total_lag"] for a in ("roll", "pitch")])
    if total < own_total:
        warnings.append(f"attitude: the log's total lag {total * 1000:.0f} ms is shorter than the simulated "
                        f"vehicle's own {own_total * 1000:.0f} ms: [unmodelled] adds none")
    td = result["thrust_drag_wind"]
    noise = result["estimate_noise"]
    tables = {
        "vehicle": {"airframe": airframe or scenario.vehicle.airframe, "mass": round(mass, 4),
                    "linear_drag": round(float(min(5.0, max(0.0, td["drag_per_mass"] * mass))), 5),
                    "thrust_model_error": 0.0},
        "flight": {"hover_thrust": round(float(min(0.95, max(0.05, td["hover_thrust"]))), 5)},
        "unmodelled": {
            "setpoint_delay": round(float(max(0.0, delay)), 4),
            "attitude_time_constant": round(float(max(0.0, lag)), 4),
            "velocity_noise": round(float(min(1.0, noise["velocity_noise"])), 5),
            # an EKF's velocity noise is low-pass: its bandwidth, unless it reaches Nyquist (white)
            "velocity_noise_bandwidth": (round(float(noise["bandwidth_hz"]), 4)
                                         if noise["bandwidth_hz"] < 0.99 * noise["nyquist_hz"] else 0.0),
            "thrust_loss_per_minute": round(float(min(0.2, max(0.0, td["thrust_loss_per_minute"]))), 5),
        },
    }
    return tables, warnings


def write(result: dict, tables: dict, scenario, out_dir) -> "Path":
    """DIR/scenario.toml (``scenario`` with the identified tables), DIR/vehicle.toml (the tables)
    and DIR/identification.json (the fit, its uncertainty and its held-out validation)."""
    import json
    from pathlib import Path


    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = scenario.model_dump(exclude_unset=True)
    data["vehicle_model"] = "ideal"
    for table, keys in tables.items():
        data[table] = {**data.get(table, {}), **keys}
    model = parse_scenario(data, "identified", sampled_check=False)
    # the identified vehicle's verdict per law: what would not fly on it (SL-FLC's sampled loop
    # with the vehicle's response, say) leaves the scenario's controllers and is reported
    refused = {law: reason for law in model.controllers
               if (reason := checks.check_law(model, law)) is not None}
    # and what the core accepts but does not fly through the scenario on this vehicle with its
    # default keys (a delay the baselines' observers were not tuned for, say): flown, and left
    # out with what happened, so that the scenario written flies every law it names
    for law in [law for law in model.controllers if law not in refused]:
        status = flight.simulate(model, law).exit_status
        if not status.startswith("completed"):
            refused[law] = (f"with its default keys it does not fly the scenario on this vehicle "
                            f"({status}); tune them: slflc tune SCENARIO --controller {law} --gains")
    result["refused_laws"] = refused
    if refused:
        data["controllers"] = [law for law in model.controllers if law not in refused] or ["flc"]
        model = parse_scenario(data, "identified")
    path = out_dir / "scenario.toml"
    write_text(path, scenario_toml(model.model_dump(exclude_unset=True),
                                   f"The vehicle `slflc identify` found in {result['log']}."))
    lines = [f"# A model of the vehicle that flew {result['log']}, from `slflc identify`."]
    for table, keys in tables.items():
        lines += ["", f"[{table}]"] + [f"{k} = {v!r}" for k, v in keys.items()]
    write_text(out_dir / "vehicle.toml", "\n".join(lines) + "\n")
    saved = {k: v for k, v in result.items() if not k.startswith("_")}
    write_text(out_dir / "identification.json",
               json.dumps({**saved, "tables": tables}, indent=2, allow_nan=False, default=float))
    paths = figures(result, out_dir / "figures") if "_series" in result else []
    write_report(result, tables, out_dir, paths)
    return path


def write_report(result: dict, tables: dict, out_dir, figure_paths) -> None:
    """DIR/report.html (self-contained) and DIR/report.md: what the log is, the fitted model
    with its bootstrap spread, the held-out validation beside the baselines, the verdict per law
    and the figures."""

    rep = Report(f"slflc identify: {Path(result['log']).name}")
    rep.paragraph(f"{result['source']}, {result['airframe'].get('kind', 'airframe unknown')} "
                  f"({result['airframe'].get('evidence', '')}); estimate from {result['estimator']}. "
                  f"Airborne {result['airborne_s']:.0f} s in {len(result['segments'])} segment(s); "
                  f"fitted on {result['training_s']:.0f} s, validated on the held-out last "
                  f"{result['validation']['holdout']:.0%} of each ({result['held_out_s']:.0f} s).")
    v = result["validation"]
    beaten = [f"{g.replace('_', ' ')} {a}" for g, axes in v.items() if g in ("attitude", "velocity_change")
              for a, r in axes.items()
              if not all(r["model"]["vaf"] > r[b]["vaf"] for b in BASELINES[g])]
    total = len(v["attitude"]) + len(v["velocity_change"])
    rep.paragraph(f"**Verdict:** on the held-out flight the model beats both baselines on "
                  f"{total - len(beaten)} of {total} signals"
                  + (f"; not on {', '.join(beaten)} (see the warnings)." if beaten else ".")
                  + f" Mass {tables.get('vehicle', {}).get('mass', float('nan')):g} kg"
                  + (" (assumed: logs do not hold it; give --mass)." if any("mass" in w for w in result["warnings"])
                     else " (given)."))
    rep.heading("The model (mean +- bootstrap standard deviation)")
    rep.table(["axis", "total lag (ms)", "delay (ms)", "lag (ms)", "gain", "bias (rad)", "disturbance's time (s)"],
              [[axis, f"{a['total_lag'] * 1e3:.0f} +- {a['total_lag_std'] * 1e3:.0f}",
                f"{a['delay'] * 1e3:.0f} +- {a['delay_std'] * 1e3:.0f}",
                f"{a['time_constant'] * 1e3:.0f} +- {a['time_constant_std'] * 1e3:.0f}",
                f"{a['gain']:.3f} +- {a['gain_std']:.3f}", f"{a['bias']:.4f} +- {a['bias_std']:.4f}",
                f"{a['disturbance_time']:.2f}"]
               for axis, a in result["attitude"].items()])
    td = result["thrust_drag_wind"]
    rep.bullets([f"{name}: {td[key]:.4g} +- {td[key + '_std']:.2g}" for name, key in (
        ("hover thrust", "hover_thrust"), ("battery thrust loss per minute", "thrust_loss_per_minute"),
        ("drag per unit mass (1/s)", "drag_per_mass"), ("wind x (m/s)", "wind_x"),
        ("wind y (m/s)", "wind_y")) if key in td and key + "_std" in td]
                + [f"the wind's change: persistence over {result['wind_change']['horizon_s']:g} s (x, y, z) "
                   + ", ".join(f"{m:.2f} +- {sd:.2f}" for m, sd in zip(result["wind_change"]["persistence"],
                                                                    result["wind_change"]["persistence_std"]))]
                + [f"estimate's velocity noise {result['estimate_noise']['velocity_noise']:.3g} m/s, "
                   f"bandwidth {result['estimate_noise']['bandwidth_hz']:.2g} Hz"])
    rep.heading("Held out: variance accounted for (VAF) beside the baselines")
    columns = ("model", "model_measured_attitude", "model_measured_attitude_constant_wind", "unchanged",
               "command", "double_integrator")
    rows = [[f"{group.replace('_', ' ')} {axis}"]
            + [f"{r[c]['vaf']:.2f}" if c in r else "-" for c in columns]
            for group in ("attitude", "velocity_change") for axis, r in v[group].items()]
    rep.table(["held-out signal", "model (from the commands)", "model (measured attitude)",
               "model (measured attitude, constant wind)", "unchanged", "the command", "double integrator"], rows)
    notes = list(result["warnings"]) + [f"{law} left out of the identified scenario: {why}"
                                        for law, why in result.get("refused_laws", {}).items()]
    if notes:
        rep.bullets(notes)
    rep.paragraph("Written: scenario.toml (flies in `slflc simulate`, `analyze`, `tune`, `campaign` "
                  "and `sitl`), vehicle.toml (the tables: " + ", ".join(tables) + "), "
                  "identification.json.")
    if figure_paths:
        rep.figures(list(figure_paths), "held out: logged against the model and the baselines")
    rep.write(out_dir)


def figures(result: dict, out_dir) -> list:
    """PNG figures of the held-out part: logged attitude against the model's (from the commands)
    and the command, and the velocity change over the horizon against the model's and the
    double integrator's; with the VAF of each in its legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from pathlib import Path

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    s, v = result["_series"], result["validation"]
    name = Path(result["log"]).name
    attitude = [(f"{a} (deg)", np.degrees(s[a]["logged"]),
                 [(f"{key} (VAF {v['attitude'][a][key]['vaf']:.2f})", np.degrees(s[a][key]), style)
                  for key, style in (("model", "C0"), ("command", "C1:"))])
                for a in ("roll", "pitch")]
    velocity = [(f"dv{axis} over {v['horizon_s']:g} s (m/s)", s[f"dv{axis}"]["logged"],
                 [(f"{key} (VAF {v['velocity_change'][axis][key]['vaf']:.2f})", s[f"dv{axis}"][key], style)
                  for key, style in (("model", "C0"), ("model_measured_attitude", "C2"),
                                     ("double_integrator", "C1:"))])
                for axis in AXES]
    paths = [out_dir / "held_out_attitude.png", out_dir / "held_out_velocity_change.png"]
    held_out_figure(plt, paths[0], f"{name}: attitude from the commands, held out", s["time"],
                    attitude, "time in the log (s), held out")
    held_out_figure(plt, paths[1], f"{name}: velocity change, held out", s["window_time"],
                    velocity, "window start in the log (s), held out")
    return paths


def held_out_figure(plt, path, title: str, time, rows, xlabel: str) -> None:
    """One panel per row (ylabel, logged, [(label, predicted, style)]): the logged signal in
    black beside each prediction, saved to ``path``."""
    fig, axes = plt.subplots(len(rows), 1, figsize=(10, 3 * len(rows)), sharex=True)
    for ax, (ylabel, logged, predictions) in zip(axes, rows):
        ax.plot(time, logged, "k", lw=1, label="logged")
        for label, values, style in predictions:
            ax.plot(time, values, style, lw=1, label=label)
        ax.set_ylabel(ylabel)
        ax.legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
