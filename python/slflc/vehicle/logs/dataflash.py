"""ArduPilot DataFlash ``.BIN`` logs (pymavlink's DFReader) as a :class:`~.table.FlightTable`.

Read: ATT (DesRoll/Roll/DesPitch/Pitch/DesYaw/Yaw, deg), CTUN (ThrOut: 0-1000 before
ArduCopter 3.6, 0-1 after), the EKF's first message by firmware (EKF1 for the EKF of 3.2-3.3,
NKF1 for EKF2, XKF1 for EKF3; core 0 where the message names its core), IMU, GPS, CURR or BAT
(battery voltage), MODE, EV (armed 10, disarmed 11, land complete 18, not landed 28), PARM and
MSG (the firmware: ArduCopter, ArduPlane ...). The time base is ATT's.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections import defaultdict

import numpy as np

from slflc.core.errors import InputError
from slflc.vehicle.logs import table

MAGIC = b"\xa3\x95"
WANTED = {"ATT", "CTUN", "EKF1", "NKF1", "XKF1", "IMU", "GPS", "CURR", "BAT", "MODE", "EV", "PARM",
          "MSG", "ARM"}
ESTIMATORS = (("XKF1", "ArduPilot EKF3 (XKF1, core 0)"), ("NKF1", "ArduPilot EKF2 (NKF1, core 0)"),
              ("EKF1", "ArduPilot EKF (EKF1)"))
EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE, EV_NOT_LANDED = 10, 11, 18, 28
#: ArduCopter FRAME_CLASS (4.0 on) that are multirotors; ArduPlane with Q_ENABLE is a VTOL
COPTER_FRAME_CLASS = {1: "quad", 2: "hexa", 3: "octa", 4: "octaquad", 5: "Y6", 7: "tri",
                      10: "single", 11: "coax", 12: "bicopter", 14: "deca", 15: "scripting",
                      16: "6DoF"}


def _why(exc) -> str:
    """An exception's text on one line, printable ASCII only (a damaged file's bytes are not)."""
    text = " ".join(str(exc).split())
    return "".join(ch for ch in text if 32 <= ord(ch) < 127)[:80]


def _messages(path) -> dict:
    """The wanted messages of the log; DFReader's complaints about bad records (it prints one
    line per skipped byte) are swallowed: a log that yields nothing usable is refused below."""
    with quiet():
        return _read_messages(path)


@contextlib.contextmanager
def quiet():
    """Standard output and error (the file descriptors: pymavlink's C indexer writes to them)
    sent to the null device."""
    import os
    import sys

    sys.stdout.flush(), sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1), os.dup2(null, 2)
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            yield
    finally:
        sys.stdout.flush(), sys.stderr.flush()
        os.dup2(saved[0], 1), os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def _read_messages(path) -> dict:
    from pymavlink import DFReader

    try:
        reader = DFReader.DFReader_binary(str(path), zero_time_base=False)
    except Exception as exc:  # noqa: BLE001 -- pymavlink raises anything on a damaged file
        raise InputError(f"{path}: not a readable DataFlash log ({_why(exc)})") from None
    out = defaultdict(list)
    try:
        while True:
            m = reader.recv_msg()
            if m is None:
                break
            kind = m.get_type()
            if kind in WANTED:
                d = m.to_dict()
                d["_t"] = m._timestamp
                out[kind].append(d)
    except Exception as exc:  # noqa: BLE001 -- a truncated or corrupt record: keep what came before
        if not out.get("ATT"):
            raise InputError(f"{path}: not a readable DataFlash log ({_why(exc)})") from None
    return out


def _column(rows, name, path, kind) -> np.ndarray:
    try:
        return np.array([float(r[name]) for r in rows])
    except KeyError:
        raise InputError(f"{path}: {kind} messages lack the field {name}") from None
    except (TypeError, ValueError):
        raise InputError(f"{path}: {kind}.{name} holds a value that is not a number") from None


def _airframe(msgs, parameters) -> dict:
    firmware = " ".join(str(m.get("Message", "")) for m in msgs.get("MSG", [])[:10])
    if "ArduPlane" in firmware:
        if parameters.get("Q_ENABLE", 0) >= 1:
            return {"kind": "VTOL", "evidence": "ArduPlane with Q_ENABLE = 1", "firmware": firmware}
        return {"kind": "fixed-wing", "evidence": "ArduPlane firmware", "firmware": firmware}
    if "ArduRover" in firmware or "ArduSub" in firmware:
        return {"kind": "other", "evidence": firmware.split()[0], "firmware": firmware}
    if "ArduCopter" in firmware or "FRAME_CLASS" in parameters or "FRAME" in parameters:
        fc = parameters.get("FRAME_CLASS")
        if fc is not None and int(fc) == 6:
            return {"kind": "helicopter", "evidence": "FRAME_CLASS = 6", "firmware": firmware}
        evidence = (f"FRAME_CLASS = {int(fc)} ({COPTER_FRAME_CLASS.get(int(fc), '?')})" if fc is not None
                    else f"ArduCopter, FRAME = {int(parameters.get('FRAME', 1))}")
        # before FRAME_CLASS (ArduCopter 3.5) the firmware was built per frame: these are quads
        preset = {1: "quad_x", 2: "hex_x", 7: "tricopter"}.get(int(fc) if fc is not None else 1)
        return {"kind": "multirotor", "evidence": evidence, "firmware": firmware, "simulated_airframe": preset}
    return {"kind": "unknown", "evidence": "no firmware message or frame parameter", "firmware": firmware}


def read(path) -> table.FlightTable:
    """The DataFlash log at ``path`` as a flight table (see the module's notes)."""
    msgs = _messages(path)
    parameters = _parameters(msgs)
    airframe = _airframe(msgs, parameters)
    for need in ("ATT", "CTUN"):
        if len(msgs.get(need, [])) < 2:
            raise InputError(f"{path}: a DataFlash log without {need} messages (has "
                             f"{', '.join(sorted(msgs)) or 'none of ATT, CTUN, EKF1'})")
    est_kind, estimator = next(((k, name) for k, name in ESTIMATORS if len(msgs.get(k, [])) >= 2),
                               (None, None))
    if est_kind is None:
        raise InputError(f"{path}: a DataFlash log without EKF1, NKF1 or XKF1 messages")
    ekf = [r for r in msgs[est_kind] if int(r.get("C", 0) or 0) == 0]
    t_att = table.check_time(path, "ATT", [r["_t"] for r in msgs["ATT"]])
    t_ekf = table.check_time(path, est_kind, [r["_t"] for r in ekf])
    t_ctun = table.check_time(path, "CTUN", [r["_t"] for r in msgs["CTUN"]])
    base = t_att
    columns = _attitude_columns(path, msgs["ATT"])
    estimate, estimator = _estimate_columns(path, base, ekf, est_kind, t_ekf, msgs["CTUN"], t_ctun,
                                            parameters, estimator)
    columns.update(estimate)
    if parameters.get("AHRS_EKF_USE") == 0:
        # the inertial nav integrates the accelerometers rotated by DCM's attitude (ATT's): its
        # climb rate is in DCM's frame, the EKF's horizontal velocity in the EKF's
        columns["vertical_nav_roll"], columns["vertical_nav_pitch"] = columns["roll"], columns["pitch"]
    thr = _column(msgs["CTUN"], "ThrOut", path, "CTUN")
    if np.nanmax(thr) > 1.5:  # 0-1000 before ArduCopter 3.6
        thr = thr / 1000.0
    columns["thrust"] = table.interpolate(base, t_ctun, thr)
    columns["armed"] = _armed(msgs, base, columns["thrust"])
    # EV's land-complete and not-landed events are left out: ArduCopter 3.3 logs the one and not
    # always the other, so throttle and height decide (see slflc.vehicle.logs.segments)
    columns.update(_battery_and_mode(path, msgs, base))
    rates = {"ATT": table.rate_hz(t_att), est_kind: table.rate_hz(t_ekf), "CTUN": table.rate_hz(t_ctun)}
    for name in ("IMU", "GPS"):
        if msgs.get(name):
            rates[name] = table.rate_hz([r["_t"] for r in msgs[name]])
    return table.assemble(path, "ArduPilot DataFlash", estimator, base, columns, rates, parameters,
                          airframe, _gyro(msgs))


def _gyro(msgs):
    """IMU's rate gyro (the first IMU's GyrX, GyrY, GyrZ: FRD, rad/s), or None."""
    imu = [r for r in msgs.get("IMU", []) if all(k in r for k in ("GyrX", "GyrY", "GyrZ"))]
    if len(imu) < 2:
        return None
    t = np.array([r["_t"] for r in imu], float)
    rates = np.array([[r["GyrX"], r["GyrY"], r["GyrZ"]] for r in imu], float)
    keep = np.concatenate([[True], np.diff(t) > 0])  # a repeated stamp once
    return t[keep], rates[keep]


def _parameters(msgs) -> dict:
    parameters = {}
    for p in msgs.get("PARM", []):
        try:
            parameters[str(p["Name"])] = float(p["Value"])
        except (KeyError, TypeError, ValueError):
            continue
    return parameters


def _attitude_columns(path, att) -> dict:
    """ATT's attitude and its set-point, in the core's frame (rad)."""
    deg = math.pi / 180.0
    a = {n: _column(att, n, path, "ATT") * deg for n in ("Roll", "Pitch", "Yaw", "DesRoll", "DesPitch", "DesYaw")}
    roll, pitch, yaw = table.angles_ned_to_core(a["Roll"], a["Pitch"], a["Yaw"])
    roll_cmd, pitch_cmd, yaw_cmd = table.angles_ned_to_core(a["DesRoll"], a["DesPitch"], a["DesYaw"])
    return {"roll": roll, "pitch": pitch, "yaw": yaw, "roll_cmd": roll_cmd, "pitch_cmd": pitch_cmd,
            "yaw_cmd": yaw_cmd}


def _estimate_columns(path, base, ekf, est_kind, t_ekf, ctun, t_ctun, parameters, estimator):
    """Position and velocity from the EKF (or the inertial nav where the EKF was not flown on),
    height, the barometer's climb rate to check against, and the EKF's attitude; and what the
    estimator was."""
    deg = math.pi / 180.0
    e = {n: table.interpolate(base, t_ekf, _column(ekf, n, path, est_kind))
         for n in ("PN", "PE", "PD", "VN", "VE", "VD")}
    x, y, z = table.vectors_ned_to_core(e["PN"], e["PE"], e["PD"])
    vx, vy, vz = table.vectors_ned_to_core(e["VN"], e["VE"], e["VD"])
    # the barometer and accelerometers' inertial nav: height above home and climb rate (cm/s)
    alt = table.interpolate(base, t_ctun, _column(ctun, "Alt", path, "CTUN"))
    climb = table.interpolate(base, t_ctun, _column(ctun, "CRt", path, "CTUN") / 100.0)
    # the barometer's own climb rate (BarAlt averaged over 1 s, differenced), to check the estimator's against
    baro = _column(ctun, "BarAlt", path, "CTUN")
    width = max(1, int(round(table.rate_hz(t_ctun))))
    smooth = np.convolve(baro, np.ones(width) / width, mode="same")
    baro_climb = table.interpolate(base, t_ctun, np.gradient(smooth, t_ctun))
    columns = {"height": alt, "climb_check": baro_climb}
    if parameters.get("AHRS_EKF_USE") == 0:  # flown on DCM and the inertial nav: the EKF is a bystander
        z, vz = alt, climb
        estimator = (f"height and climb rate from the inertial nav (CTUN Alt, CRt; in DCM's attitude, ATT's), "
                     f"horizontal position and velocity from {estimator} (AHRS_EKF_USE = 0: logged, not flown on)")
    columns.update({"x": x, "y": y, "z": z, "vx": vx, "vy": vy, "vz": vz})
    if all(n in ekf[0] for n in ("Roll", "Pitch", "Yaw")):  # the EKF's own attitude: its velocity's frame
        ea = [_column(ekf, n, path, est_kind) * deg for n in ("Roll", "Pitch", "Yaw")]
        ea[2] = np.unwrap(ea[2])
        columns.update(zip(("nav_roll", "nav_pitch", "nav_yaw"),
                           table.angles_ned_to_core(*(table.interpolate(base, t_ekf, a) for a in ea))))
    return columns, estimator


def _armed(msgs, base, thrust) -> np.ndarray:
    """Armed (1) or not (0): from EV's arming events and ARM; without either, while the motors
    are driven."""
    events = [(r["_t"], int(r.get("Id", -1))) for r in msgs.get("EV", [])]
    arm = [(t, 1.0 if i == EV_ARMED else 0.0) for t, i in events if i in (EV_ARMED, EV_DISARMED)]
    arm += [(r["_t"], float(r.get("ArmState", 0))) for r in msgs.get("ARM", [])]
    arm.sort()
    if arm:
        return table.hold(base, [t for t, _ in arm], [v for _, v in arm], 0.0).astype(float)
    return (np.nan_to_num(thrust) > 0).astype(float)


def _battery_and_mode(path, msgs, base) -> dict:
    columns = {}
    battery = msgs.get("BAT") or msgs.get("CURR") or []
    if battery and "Volt" in battery[0]:
        volt = _column(battery, "Volt", path, "BAT" if msgs.get("BAT") else "CURR")
        if np.nanmax(volt) > 100:  # centivolts in the old CURR
            volt = volt / 100.0
        volt[volt <= 0] = np.nan
        columns["voltage"] = table.interpolate(base, [r["_t"] for r in battery], volt)
    modes = [(r["_t"], str(r.get("Mode", r.get("ModeNum", "")))) for r in msgs.get("MODE", [])]
    if modes:
        columns["mode"] = table.hold(base, [t for t, _ in modes], [m for _, m in modes], "")
    return columns
