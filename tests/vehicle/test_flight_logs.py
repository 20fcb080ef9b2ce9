"""`slflc identify` on real autopilots' logs (../shared/flight-logs, or $SLFLC_FLIGHT_LOGS):
issue 26's "Done when", against reference computations written here, independently of the
package's fits: a delay + first-order lag + constant bias fitted by scipy's optimiser on a 1 ms
simulation, and the command-to-attitude lag by cross-correlation."""

from __future__ import annotations

import os
import subprocess
import sys
from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy import optimize, signal

pytestmark = pytest.mark.slow  # identification on real logs: seconds a test

ROOT = Path(__file__).resolve().parents[2]  # the project's root (tests/vehicle/../..)
LOGS = Path(os.environ.get("SLFLC_FLIGHT_LOGS", ROOT.parent / "shared" / "flight-logs"))
needs_logs = pytest.mark.skipif(not LOGS.is_dir(), reason=f"no real flight logs at {LOGS} (see "
                                "shared/flight-logs/README.md; set SLFLC_FLIGHT_LOGS)")
FLIGHTS = ("09-10-2014_25.BIN", "10-11-2014_103.BIN", "14-11-2014_118.BIN", "15-12-2014_16.BIN",
           "6-11-2014_Loiter_RTL.bin")
#: where the issue's bullets do not hold on these logs, as measured (strict: a change that makes
#: one hold shows here), each with its reason; the tests below the bullets' measure each reason
#: on the log itself. Every log has AHRS_EKF_USE = 0: it flew on DCM attitude and the inertial
#: nav (CTUN Alt, CRt: the table's z and vz, in DCM's frame); EKF1's horizontal velocity was
#: logged, not flown on (no log holds the inertial nav's horizontal velocity).
UNEXPLAINED_09_10 = ("09-10's horizontal velocity (EKF1) is not what its thrust and attitude drive, not even "
                     "in sample: the model fitted on the training part explains VAF 0.18 (x, y) of that very "
                     "part (0.68-0.95 on the other flights); EKF1's velocity change against its "
                     "accelerometers rotated by EKF1's attitude: r^2 0.06, 0.08 (0.57-0.99 elsewhere); GPS "
                     "5 satellites, no 3D fix for 31 % of the airborne time from t = 70 s")
GAIN_CHANGED = ("held out, the attitude followed its command with a gain changed from training's (the "
                "test's cross-correlation slope: {}), which no fit on the training part can know")
BEATS_BOTH_FAILS = {
    ("09-10-2014_25.BIN", "x"): UNEXPLAINED_09_10, ("09-10-2014_25.BIN", "y"): UNEXPLAINED_09_10,
    # from the measured attitude 14-11's dv y reaches VAF 0.83: the roll predicted from DesRoll is
    # what misses, in loiter as in RTL, modes flown in both parts
    ("14-11-2014_118.BIN", "y"): GAIN_CHANGED.format("roll 0.74 training, 0.43 held out"),
    # the held-out part is 73 % RTL, the training part has none; loiter's gain is unchanged
    ("6-11-2014_Loiter_RTL.bin", "pitch"): GAIN_CHANGED.format("pitch 0.74 training, 0.32 held out, "
                                                               "0.31 in RTL"),
}
HORIZONTAL_FAILS = {("09-10-2014_25.BIN", "x"): UNEXPLAINED_09_10, ("09-10-2014_25.BIN", "y"): UNEXPLAINED_09_10}
#: the attitude axes whose held-out gain changed (above), and the velocity change they drive
GAIN_CHANGED_AXES = {("14-11-2014_118.BIN", "roll"), ("6-11-2014_Loiter_RTL.bin", "pitch")}


@lru_cache(maxsize=None)
def identified(name: str):
    from slflc.vehicle import log_identification as li
    from slflc.vehicle.logs.read import read_flight

    table = read_flight(LOGS / "ardupilot" / name)
    result = li.identify_log(table)
    segments = li.seg.usable_flight(table)
    train, test = li.split(table, segments, result["validation"]["holdout"])
    return table, result, train, test


def _respond(t, c, delay, tau, bias, y0):
    """tau y' = c(t - delay) + bias - y, Euler on a 1 ms grid, read back on t."""
    fine = np.arange(t[0], t[-1] + 1e-9, 0.001)
    u = np.interp(fine - delay, t, c) + bias
    a = 0.001 / max(tau, 1e-3)
    # y[k] = y[k-1] + a (u[k-1] - y[k-1]), from y0 (forward Euler: owes nothing to the package)
    y = signal.lfilter([0.0, a], [1.0, a - 1.0], u, zi=[y0])[0]
    return np.interp(t, fine, y)


def reference_attitude_vaf(table, train, test, axis):
    """Held-out VAF of a delay + first-order lag + bias fitted (Nelder-Mead) on the training part."""
    f = table.frame
    t, c, y = f["time"].to_numpy(), f[f"{axis}_cmd"].to_numpy(), f[axis].to_numpy()

    def cost(x):
        d, tau, b = x
        if not (0 <= d <= 0.6 and 0.001 <= tau <= 1.0):
            return 1e9
        return sum(np.sum((_respond(t[p], c[p], d, tau, b, y[p][0]) - y[p])[int(2 / np.median(np.diff(t[p]))):] ** 2)
                   for p in train)

    best = min((optimize.minimize(cost, x0, method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-9})
                for x0 in ([0.1, 0.05, 0.0], [0.2, 0.1, 0.0])), key=lambda r: r.fun)
    d, tau, b = best.x
    ys = np.concatenate([y[p] for p in test])
    pred = np.concatenate([_respond(t[p], c[p], d, tau, b, y[p][0]) for p in test])
    return 1 - np.var(ys - pred) / np.var(ys)


def cross_correlation_lag(table, pieces, axis):
    """The lag (s) at which the delayed command best correlates with the attitude (1 ms steps)."""
    f = table.frame
    t, c, y = f["time"].to_numpy(), f[f"{axis}_cmd"].to_numpy(), f[axis].to_numpy()
    lags = np.arange(0.0, 0.6, 0.001)
    score = []
    for lag in lags:
        a = np.concatenate([np.interp(t[p] - lag, t[p], c[p])[int(0.6 / np.median(np.diff(t[p]))):] for p in pieces])
        b = np.concatenate([y[p][int(0.6 / np.median(np.diff(t[p]))):] for p in pieces])
        score.append(np.corrcoef(a, b)[0, 1])
    return float(lags[int(np.argmax(score))])


def _known(cases, name, axis):
    return pytest.mark.xfail(strict=True, reason=f"measured: {cases[(name, axis)]}") \
        if (name, axis) in cases else []


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
@pytest.mark.parametrize("axis", ["roll", "pitch", "x", "y", "z"])
def test_model_beats_both_baselines_on_held_out_flight(name, axis, request):
    if (name, axis) in BEATS_BOTH_FAILS:
        request.applymarker(_known(BEATS_BOTH_FAILS, name, axis))
    _, result, _, _ = identified(name)
    v = result["validation"]
    r, baselines = ((v["attitude"][axis], ("unchanged", "command")) if axis in ("roll", "pitch")
                    else (v["velocity_change"][axis], ("unchanged", "double_integrator")))
    for b in baselines:
        assert r["model"]["vaf"] > r[b]["vaf"], (b, r)
        assert r["model"]["nrmse"] < r[b]["nrmse"], (b, r)


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_attitude_prediction_at_least_as_good_as_delay_lag_bias(name, axis):
    table, result, train, test = identified(name)
    reference = reference_attitude_vaf(table, train, test, axis)
    assert result["validation"]["attitude"][axis]["model"]["vaf"] >= reference - 0.01, reference


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
@pytest.mark.parametrize("axis", ["x", "y"])
def test_thrust_and_drag_explain_horizontal_velocity_change(name, axis, request):
    if (name, axis) in HORIZONTAL_FAILS:
        request.applymarker(_known(HORIZONTAL_FAILS, name, axis))
    _, result, _, _ = identified(name)
    assert result["validation"]["velocity_change"][axis]["model_measured_attitude"]["vaf"] >= 0.5


# --- the reasons of the strict xfails above, measured on the logs -------------------------------

@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
@pytest.mark.parametrize("axis", ["x", "y"])
def test_horizontal_velocity_change_is_explained_in_sample_but_where_the_log_is_at_fault(name, axis):
    """Fitted on the training part and scored on that same part, the model fed the measured
    attitude explains the horizontal velocity change of every flight but 09-10's; identify says so
    in one warning there."""
    _, result, _, _ = identified(name)
    in_sample = result["validation"]["in_sample"]["velocity_change"][axis]["vaf"]
    if (name, axis) in HORIZONTAL_FAILS:
        assert in_sample < 0.3, in_sample
        assert any(w.startswith("in sample:") and f"({axis})" in w for w in result["warnings"]), result["warnings"]
    else:
        assert in_sample >= 0.5, in_sample
        assert not any(w.startswith("in sample:") for w in result["warnings"]), result["warnings"]


def _dataflash(path, kinds):
    """The messages of ``kinds`` in a DataFlash log, read by pymavlink alone (their fields and
    their time stamp '_t')."""
    from pymavlink import DFReader

    out = {k: [] for k in kinds}
    reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    while (m := reader.recv_msg()) is not None:
        if m.get_type() in out:
            out[m.get_type()].append({**m.to_dict(), "_t": m._timestamp})
    return out


def accelerometers_against_velocity(name, pieces_of_table):
    """r^2 per horizontal axis between EKF1's velocity change over 1 s windows (every 0.1 s of the
    pieces) and the IMU's accelerometers (FRD) rotated to NED by EKF1's own attitude (ZYX Euler)
    and integrated over the same windows: what the log's velocity owes to the accelerations
    measured, whatever model of thrust and drag."""
    table, pieces = pieces_of_table
    m = _dataflash(LOGS / "ardupilot" / name, ("ATT", "EKF1", "IMU"))
    col = lambda kind, f: np.array([float(r[f]) for r in m[kind]])  # noqa: E731
    t0 = m["ATT"][0]["_t"]  # the table's time origin (ATT's first sample)
    ti, te = col("IMU", "_t") - t0, col("EKF1", "_t") - t0
    keep = np.concatenate([[True], np.diff(ti) > 0])
    ti = ti[keep]
    roll, pitch, yaw = (np.interp(ti, te, np.unwrap(np.radians(col("EKF1", k)))) for k in ("Roll", "Pitch", "Yaw"))
    f = np.stack([col("IMU", k)[keep] for k in ("AccX", "AccY", "AccZ")])
    cr, sr, cp, sp, cy, sy = np.cos(roll), np.sin(roll), np.cos(pitch), np.sin(pitch), np.cos(yaw), np.sin(yaw)
    north = cy * cp * f[0] + (cy * sp * sr - sy * cr) * f[1] + (cy * sp * cr + sy * sr) * f[2]
    east = sy * cp * f[0] + (sy * sp * sr + cy * cr) * f[1] + (sy * sp * cr - cy * sr) * f[2]
    time = table.frame["time"].to_numpy()
    s = np.concatenate([np.arange(time[p[0]], time[p[-1]] - 1.0, 0.1) for p in pieces])
    out = []
    for a, v in ((north, "VN"), (east, "VE")):
        integral = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(ti) * (a[1:] + a[:-1]))])
        measured = np.interp(s + 1.0, ti, integral) - np.interp(s, ti, integral)
        logged = np.interp(s + 1.0, te, col("EKF1", v)) - np.interp(s, te, col("EKF1", v))
        out.append(float(np.corrcoef(measured, logged)[0, 1] ** 2))
    return out  # x (north), y (west: the same r^2 as east)


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
def test_09_10s_velocity_change_is_not_its_accelerometers(name):
    """Independently of the package: on the training part, EKF1's horizontal velocity change
    follows the accelerometers in EKF1's own frame on every flight but 09-10 (r^2 0.57-0.99 against
    0.06, 0.08). (Held out, 10-11's falls to 0.18, 0.47 while the model still reaches 0.68, 0.61
    there: the accelerometers, 50 Hz samples of a vibrating airframe, are the weaker measurement.)"""
    table, _, train, _ = identified(name)
    r2 = accelerometers_against_velocity(name, (table, train))
    if (name, "x") in HORIZONTAL_FAILS:
        assert max(r2) < 0.2, r2
    else:
        assert min(r2) >= 0.5, r2


def cross_correlation_gain(table, pieces, axis):
    """The slope of the attitude on the command delayed by the cross-correlation lag
    (:func:`cross_correlation_lag`): how far the attitude followed its command."""
    f = table.frame
    t, c, y = f["time"].to_numpy(), f[f"{axis}_cmd"].to_numpy(), f[axis].to_numpy()
    lag = cross_correlation_lag(table, pieces, axis)
    skip = lambda p: int(0.6 / np.median(np.diff(t[p])))  # noqa: E731
    a = np.concatenate([np.interp(t[p] - lag, t[p], c[p])[skip(p):] for p in pieces])
    b = np.concatenate([y[p][skip(p):] for p in pieces])
    return float(np.polyfit(a, b, 1)[0])


@needs_logs
@pytest.mark.parametrize("name, axis", sorted(GAIN_CHANGED_AXES))
def test_where_the_attitude_from_the_commands_misses_its_gain_changed(name, axis):
    """14-11's roll (its dv y) and 6-11's pitch: held out, the attitude followed its command with
    under two thirds of the training part's gain, by the test's own cross-correlation; identify
    warns of it. 6-11's held-out part is mostly RTL, which its training part never flew."""
    table, result, train, test = identified(name)
    trained, held = cross_correlation_gain(table, train, axis), cross_correlation_gain(table, test, axis)
    assert held < 2.0 / 3.0 * trained, (trained, held)
    assert any(w.startswith(f"held out: {axis} followed its command with gain") for w in result["warnings"])
    if name.startswith("6-11"):
        mode = table.frame["mode"].to_numpy()
        rtl = lambda pieces: np.mean(np.concatenate([mode[p] for p in pieces]) == "6")  # noqa: E731
        assert rtl(train) == 0.0 and rtl(test) > 0.6, (rtl(train), rtl(test))


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_total_lag_within_30_ms_of_cross_correlation(name, axis):
    table, result, train, _ = identified(name)
    lag = cross_correlation_lag(table, train, axis)
    fitted = result["attitude"][axis]
    assert abs(fitted["total_lag"] - lag) <= 0.030, (fitted, lag)
    assert 0 < fitted["total_lag_std"] < 0.05  # an uncertainty is reported, and it is small


def _identify(path, tmp_path):
    return subprocess.run([sys.executable, "-m", "slflc.cli", "identify", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=300)


@needs_logs
@pytest.mark.parametrize("path, says", [
    ("px4/sample.ulg", "never armed"),
    ("px4/sample_log_small.ulg", "a log of a VTOL (MAV_TYPE = 22"),
    ("px4/sample_px4_events.ulg", "airborne 11."),
    ("ardupilot/31-3-2015_83.BIN", "EKF velocity diverged at t = 16"),
])
def test_logs_without_a_usable_flight_are_refused_for_what_they_are(path, says, tmp_path):
    r = _identify(LOGS / path, tmp_path)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0] and path.split("/")[1] in lines[0], r.stderr


@needs_logs
@pytest.mark.parametrize("name", FLIGHTS)
def test_identify_writes_a_scenario_and_a_report_on_every_usable_flight(name, tmp_path):
    """Every usable flight's identified vehicle is one the simulator takes (a total delay of
    0.2 s and more included) and comes with its report (the fit is the other tests', cached)."""
    from slflc.scenario import Scenario
    from slflc.vehicle import log_identification as li

    _, result, _, _ = identified(name)
    result = dict(result)
    tables, _ = li.scenario_tables(result, Scenario(), None)
    out = tmp_path / "out"
    li.write(result, tables, Scenario(), out)
    assert (out / "report.html").stat().st_size > 10_000  # the figures are embedded
    assert "Held out" in (out / "report.md").read_text()
    for args in (["analyze", str(out / "scenario.toml"), "--no-flights", "--json"],
                 # every law the scenario names flies it (those that do not were left out)
                 ["simulate", str(out / "scenario.toml"), "--out", str(tmp_path / "sim")]):
        run = subprocess.run([sys.executable, "-m", "slflc.cli", *args], capture_output=True,
                             text=True, timeout=300)
        assert run.returncode == 0, args[0] + ": " + run.stdout + run.stderr


@needs_logs
def test_identify_writes_a_scenario_that_flies(tmp_path):
    r = _identify(LOGS / "ardupilot" / "10-11-2014_103.BIN", tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    import json
    import tomllib

    data = json.loads((tmp_path / "out" / "identification.json").read_text())
    assert data["airframe"]["simulated_airframe"] == "quad_x"  # ArduCopter, FRAME = 1 (X)
    assert "AHRS_EKF_USE = 0" in data["estimator"]
    assert tomllib.loads((tmp_path / "out" / "vehicle.toml").read_text())["vehicle"]["airframe"] == "quad_x"
    # the identified scenario tunes as it is (one trial: the scenario's own parameters)
    tune = subprocess.run([sys.executable, "-m", "slflc.cli", "tune", str(tmp_path / "out" / "scenario.toml"),
                           "--controller", "flc", "--trials", "1", "--seeds", "1", "--duration", "3",
                           "--serial", "--no-progress", "--out", str(tmp_path / "tune")],
                          capture_output=True, text=True, timeout=300)
    assert tune.returncode == 0, tune.stdout + tune.stderr
    # every law the identified vehicle accepts flies; one it refuses (SL-FLC at the paper's
    # rates, whose sampled loop with this vehicle's 0.3 s response is unstable) is said so
    for law, reason in data["refused_laws"].items():
        assert ("sampled loop is unstable" in reason or "does not fly the scenario" in reason) \
            and law in r.stderr
    flown = "sl_flc" if "sl_flc" not in data["refused_laws"] else "flc"
    sim = subprocess.run([sys.executable, "-m", "slflc.cli", "simulate", str(tmp_path / "out" / "scenario.toml"),
                          "--duration", "5", "--controller", flown, "--out", str(tmp_path / "sim")],
                         capture_output=True, text=True, timeout=300)
    assert sim.returncode == 0, sim.stdout + sim.stderr


def _bad_logs(tmp_path):
    """(file, what the one line must say) for logs that are damaged or of the wrong vehicle."""
    rng = np.random.default_rng(3)
    out = []
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(rng.bytes(4096))
    out.append((garbage, "neither an slflc CSV nor a PX4 ULog, an ArduPilot DataFlash log or a ROS 2 bag"))
    empty = tmp_path / "empty.BIN"
    empty.write_bytes(b"")
    out.append((empty, "an empty file"))
    fake_ulog = tmp_path / "fake.ulg"
    fake_ulog.write_bytes(b"ULog\x01\x12\x35\x01" + rng.bytes(2000))
    out.append((fake_ulog, "ULog"))
    fake_df = tmp_path / "fake.BIN"
    fake_df.write_bytes(b"\xa3\x95\x80" + rng.bytes(3000))
    out.append((fake_df, "DataFlash"))
    text = tmp_path / "text.csv"
    from slflc.vehicle.flight_log import COLUMNS

    text.write_text(",".join(COLUMNS) + "\n" + ",".join("abc" if c == "x" else ("offboard" if c == "phase" else "0")
                                                         for c in COLUMNS) + "\n")
    out.append((text, "not a number"))
    if LOGS.is_dir():
        source = (LOGS / "ardupilot" / "10-11-2014_103.BIN").read_bytes()
        truncated = tmp_path / "truncated.BIN"
        truncated.write_bytes(source[: len(source) // 50])
        out.append((truncated, "airborne"))
        plane = tmp_path / "plane.BIN"
        plane.write_bytes(source.replace(b"ArduCopter", b"ArduPlane "))  # same length: the firmware says a plane
        out.append((plane, "fixed-wing"))
    return out


def test_bad_logs_give_one_line_naming_the_file(tmp_path):
    for path, says in _bad_logs(tmp_path):
        r = _identify(path, tmp_path)
        assert r.returncode == 2 and "Traceback" not in r.stderr, (path, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and path.name in lines[0] and says in lines[0], (path, r.stderr)


# --- a simulated vehicle of known parameters, written as an ArduPilot DataFlash log -----------

DF_FORMATS = {  # ArduCopter 3.3's (from the real logs above): name -> (type, format, columns)
    "FMT": (128, "BBnNZ", "Type,Length,Name,Format,Columns"),
    "PARM": (129, "Nf", "Name,Value"),
    "MSG": (132, "Z", "Message"),
    "EV": (13, "B", "Id"),
    "ATT": (1, "IccccCCCC", "TimeMS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw"),
    "CTUN": (4, "Ihhhffecchh", "TimeMS,ThrIn,AngBst,ThrOut,DAlt,Alt,BarAlt,DSAlt,SAlt,DCRt,CRt"),
    "EKF1": (140, "IccCffffffccc", "TimeMS,Roll,Pitch,Yaw,VN,VE,VD,PN,PE,PD,GX,GY,GZ"),
}
_STRUCT = {"B": ("B", 1), "I": ("I", 1), "f": ("f", 1), "h": ("h", 1), "c": ("h", 100), "C": ("H", 100),
           "e": ("i", 100), "n": ("4s", 1), "N": ("16s", 1), "Z": ("64s", 1)}


def _df_record(name, *values):
    import struct

    kind, fmt, _ = DF_FORMATS[name]
    packed = b""
    for ch, v in zip(fmt, values):
        code, scale = _STRUCT[ch]
        packed += struct.pack("<" + code, v.encode() if isinstance(v, str) else
                              (int(round(v * scale)) if code not in ("f",) else float(v)))
    return bytes([0xA3, 0x95, kind]) + packed


def write_dataflash(path, rows, parameters):
    import struct

    out = bytearray()
    for name, (kind, fmt, cols) in DF_FORMATS.items():
        length = 3 + sum(struct.calcsize("<" + _STRUCT[c][0]) for c in fmt)
        out += _df_record("FMT", kind, length, name, fmt, cols)
    out += _df_record("MSG", "ArduCopter V3.3 (slflc's simulated vehicle)")
    for k, v in parameters.items():
        out += _df_record("PARM", k, v)
    out += _df_record("EV", 10)  # armed
    for r in rows:
        out += _df_record(*r)
    Path(path).write_bytes(bytes(out))


KNOWN = {"setpoint_delay": 0.05, "attitude_time_constant": 0.05, "linear_drag": 0.3, "mass": 2.0,
         "hover_thrust": 0.5}


@lru_cache(maxsize=None)
def fly_known_vehicle(rate_hz=50.0, duration=120.0, seed=5):
    """The simulated vehicle (the core's, with KNOWN's unmodelled delay and lag and drag) under
    random roll and pitch steps damped by its speed, thrust varying about hover; its true state
    logged at ``rate_hz`` as ArduCopter would (NED, degrees, ThrOut 0-1000)."""
    from slflc import _core
    from slflc.scenario import configuration
    from slflc.scenario import parse_scenario

    # a quadrotor (the tricopter's tilted tail rotor pushes sideways: its thrust is not along body z)
    scenario = parse_scenario({"name": "known", "vehicle": {"airframe": "quad_x", "mass": KNOWN["mass"],
                                                           "linear_drag": KNOWN["linear_drag"]},
                               "unmodelled": {"setpoint_delay": KNOWN["setpoint_delay"],
                                              "attitude_time_constant": KNOWN["attitude_time_constant"]}}, "known")
    vehicle = _core.SimulatedVehicle(configuration.flight_config(scenario, "flc"))
    vehicle.place_at_rest(0.0, 0.0, 5.0)
    rng = np.random.default_rng(seed)
    h, g, m = 1.0 / rate_hz, 9.80665, KNOWN["mass"]
    rows, step, next_step, extra = [], np.zeros(2), 0.0, 0.0
    for k in range(int(duration * rate_hz)):
        t = k * h
        x, y, z = vehicle.position
        vx, vy, vz = vehicle.velocity
        roll, pitch, yaw = vehicle.attitude
        if t >= next_step:
            step = rng.uniform(-0.08, 0.08, 2)
            extra = rng.uniform(-0.08, 0.08)
            next_step = t + rng.uniform(0.4, 2.0)
        roll_cmd, pitch_cmd = step[0] + 0.1 * vy, step[1] - 0.1 * vx
        thrust = m * g * (1.0 + extra - 0.3 * vz - 0.1 * (z - 5.0)) / (np.cos(roll) * np.cos(pitch))
        u = KNOWN["hover_thrust"] * thrust / (m * g)
        ms = int(round(1000 * t)) + 1000
        deg = np.degrees
        rows.append(("ATT", ms, deg(roll_cmd), deg(roll), deg(-pitch_cmd), deg(-pitch), deg(-yaw) % 360,
                     deg(-yaw) % 360, 0, 0))
        rows.append(("EKF1", ms, deg(roll), deg(-pitch), deg(-yaw) % 360, vx, -vy, -vz, x, -y, -z, 0, 0, 0))
        rows.append(("CTUN", ms, int(u * 1000), 0, int(round(u * 1000)), 0.0, z, z, 0, 0, 0, int(round(vz * 100))))
        assert vehicle.advance(_core.AttitudeThrustCommand(roll_cmd, pitch_cmd, 0.0, thrust), h), vehicle.exit_status
    return scenario, rows


def test_a_known_vehicle_logged_as_dataflash_is_recovered(tmp_path):
    from slflc.vehicle import log_identification as li
    from slflc.vehicle.logs.read import log_format, read_flight

    scenario, rows = fly_known_vehicle()
    path = tmp_path / "known.log"  # no .BIN: the format is told by content
    write_dataflash(path, rows, {"FRAME": 1.0, "AHRS_EKF_USE": 1.0})
    assert log_format(path) == "dataflash"
    assert_known_vehicle_recovered(li.identify_log(read_flight(path)))


def assert_known_vehicle_recovered(result) -> None:
    """KNOWN's hover thrust, drag and no wind, and the total lag of the simulator's own loop plus
    the known delay and lag (lags add at low frequency), within the tests' tolerances."""
    from slflc.scenario import parse_scenario
    from slflc.vehicle import log_identification as li

    own = li.simulator_attitude_response(parse_scenario({"name": "own", "vehicle": {"airframe": "quad_x"}}, "own"))
    td = result["thrust_drag_wind"]
    assert td["hover_thrust"] == pytest.approx(KNOWN["hover_thrust"], abs=0.01)
    assert td["drag_per_mass"] == pytest.approx(KNOWN["linear_drag"] / KNOWN["mass"], abs=0.03)
    assert abs(td["wind_x"]) < 0.3 and abs(td["wind_y"]) < 0.3
    for axis in ("roll", "pitch"):
        expected = own[axis]["total_lag"] + KNOWN["setpoint_delay"] + KNOWN["attitude_time_constant"]
        assert result["attitude"][axis]["total_lag"] == pytest.approx(expected, abs=0.02), (axis, own)


def test_replay_of_the_known_vehicle_through_itself_follows_its_log(tmp_path):
    """Each window starts at the logged state (place_at), so the vehicle that wrote the log,
    fed its commands again, stays on the logged attitude and velocity."""
    from slflc.vehicle import replay
    from slflc.vehicle.logs.read import read_flight

    scenario, rows = fly_known_vehicle(duration=40.0)
    path = tmp_path / "known.BIN"
    write_dataflash(path, rows, {"FRAME": 1.0, "AHRS_EKF_USE": 1.0})
    assert scenario.flight.hover_thrust == KNOWN["hover_thrust"]
    result = replay.replay(read_flight(path), scenario)
    assert result["windows"] >= 9 and not result["failed"], result["failed"]
    assert result["rms"]["roll"] < 0.01 and result["rms"]["pitch"] < 0.01, result["rms"]  # rad
    # m/s; about 0.04 (the set-points in the link's 50 ms delay at a window's start are not in
    # the log); windows started at rest instead reach 0.25
    assert max(result["rms"][n] for n in ("vx", "vy", "vz")) < 0.08, result["rms"]
    paths = replay.write(result, tmp_path / "out")
    assert all(p.exists() for p in paths)


def test_dataflash_time_going_back_is_one_line_and_nan_rows_are_left_out(tmp_path):
    scenario, rows = fly_known_vehicle(duration=40.0)
    back = [list(r) for r in rows]
    k = next(i for i, r in enumerate(back) if r[0] == "ATT" and r[1] > 20000)
    back[k][1] -= 5000  # ATT's TimeMS 5 s back
    path = tmp_path / "back.BIN"
    write_dataflash(path, [tuple(r) for r in back], {"FRAME": 1.0, "AHRS_EKF_USE": 1.0})
    r = _identify(path, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "back.BIN" in lines[0] and "time goes back" in lines[0], r.stderr
    holes = [tuple(float("nan") if (r[0] == "EKF1" and 400 <= i % 3000 < 500 and j in (5, 6, 7)) else v
                   for j, v in enumerate(r)) for i, r in enumerate(rows)]
    path = tmp_path / "holes.BIN"
    write_dataflash(path, holes, {"FRAME": 1.0, "AHRS_EKF_USE": 1.0})
    r = _identify(path, tmp_path)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stdout + r.stderr


# ---- a ULog writer (the format: PX4's ULog file format documentation; what pyulog reads) -------

def _ulog_message(kind: bytes, payload: bytes) -> bytes:
    import struct

    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(path, topics: dict, parameters: dict) -> None:
    """A ULog file holding ``topics`` (name -> (fields [(type, name)], rows of values, the first
    a uint64 timestamp in us)) and float ``parameters``."""
    import struct

    codes = {"uint64_t": "Q", "float": "f", "uint8_t": "B", "bool": "?", "int32_t": "i"}
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _ulog_message(b"B", bytes(8) + bytes(8) + struct.pack("<3Q", 0, 0, 0))  # flag bits
    for name, (fields, _) in topics.items():
        spec = ";".join(f"{t} {n}" for t, n in fields) + ";"
        out += _ulog_message(b"F", f"{name}:{spec}".encode())
    key = b"char[4] sys_name"
    out += _ulog_message(b"I", bytes([len(key)]) + key + b"PX4\x00")
    for k, v in parameters.items():
        key = f"float {k}".encode()
        out += _ulog_message(b"P", bytes([len(key)]) + key + struct.pack("<f", v))
    for msg_id, name in enumerate(topics):
        out += _ulog_message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
    rows = sorted((row[0], msg_id, row) for msg_id, (_, (fields, data)) in enumerate(topics.items())
                  for row in data)
    fields_of = [fields for fields, _ in topics.values()]
    for _, msg_id, row in rows:
        fmt = "<" + "".join(codes[t.split("[")[0]] * (int(t.split("[")[1][:-1]) if "[" in t else 1)
                            for t, _ in fields_of[msg_id])
        flat = [x for v in row for x in (v if isinstance(v, (list, tuple)) else [v])]
        out += _ulog_message(b"D", struct.pack("<H", msg_id) + struct.pack(fmt, *flat))
    Path(path).write_bytes(bytes(out))


def known_vehicle_as_ulog(path, rows) -> None:
    """fly_known_vehicle's rows (ArduCopter's messages) as PX4 would log them: quaternions, NED,
    thrust_body[2] = -thrust, vehicle_status armed (arming_state 2), a quadrotor (MAV_TYPE 2)."""
    from slflc import _core

    att, sp, pos = [], [], []
    for r in rows:
        us = int(r[1]) * 1000 + 3_000_000  # after 3 s on the ground (below)
        if r[0] == "ATT":
            roll_cmd, roll, pitch_cmd, pitch, yaw = np.radians([r[2], r[3], r[4], r[5], r[7]])
            att.append((us, list(_core.quaternion_from_euler(roll, pitch, yaw))))
            sp.append((us, float(roll_cmd), float(pitch_cmd), float(yaw), [0.0, 0.0, 0.0]))
        elif r[0] == "EKF1":
            pos.append((us, r[8], r[9], r[10], r[5], r[6], r[7]))  # PN, PE, PD, VN, VE, VD
        elif r[0] == "CTUN":
            sp[-1] = (*sp[-1][:4], [0.0, 0.0, -r[4] / 1000.0])  # ThrOut
    t0, t1 = att[0][0], att[-1][0]
    # the log begins as PX4's do, on the ground and disarmed (3 s at the local frame's origin),
    # so that the segmentation finds the ground from the log itself
    ground = range(t0 - 3_000_000, t0, 20_000)
    att = [(t, [1.0, 0.0, 0.0, 0.0]) for t in ground] + att
    sp = [(t, 0.0, 0.0, 0.0, [0.0, 0.0, 0.0]) for t in ground] + sp
    pos = [(t, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) for t in ground] + pos
    status = [(t, 1, 4) for t in ground[::25]] + [(t, 2, 14) for t in range(t0, t1, 500_000)]
    landed = [(t, True) for t in ground[::25]] + [(t, False) for t in range(t0, t1, 500_000)]
    write_ulog(path, {
        "vehicle_attitude": ([("uint64_t", "timestamp"), ("float[4]", "q")], att),
        "vehicle_attitude_setpoint": ([("uint64_t", "timestamp"), ("float", "roll_body"), ("float", "pitch_body"),
                                       ("float", "yaw_body"), ("float[3]", "thrust_body")], sp),
        "vehicle_local_position": ([("uint64_t", "timestamp")] + [("float", n) for n in ("x", "y", "z", "vx", "vy", "vz")],
                                   pos),
        "vehicle_status": ([("uint64_t", "timestamp"), ("uint8_t", "arming_state"), ("uint8_t", "nav_state")], status),
        "vehicle_land_detected": ([("uint64_t", "timestamp"), ("bool", "landed")], landed),
    }, {"MAV_TYPE": 2.0, "SYS_AUTOSTART": 4001.0})


def test_a_known_vehicle_logged_as_ulog_is_recovered(tmp_path):
    """The same known vehicle, logged in PX4's format (a ULog this test writes): the same values
    recovered within the same tolerances as from its DataFlash log."""
    from slflc.vehicle import log_identification as li
    from slflc.vehicle.logs.read import log_format, read_flight

    _, rows = fly_known_vehicle()
    path = tmp_path / "known.bin"  # the name says nothing: the content does
    known_vehicle_as_ulog(path, rows)
    assert log_format(path) == "ulog"
    table = read_flight(path)
    assert table.airframe["simulated_airframe"] == "quad_x" and table.source == "PX4 ULog"
    assert_known_vehicle_recovered(li.identify_log(table))


@needs_logs
def test_report_says_a_dataflash_log_is_for_identify(tmp_path):
    r = subprocess.run([sys.executable, "-m", "slflc.cli", "report", str(LOGS / "ardupilot" / "15-12-2014_16.BIN"),
                        "--out", str(tmp_path / "r")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "an ArduPilot DataFlash log" in r.stderr and "slflc identify" in r.stderr, r.stderr
