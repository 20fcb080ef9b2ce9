"""PX4 ULog files (pyulog) as a :class:`~.table.FlightTable`.

Topics, old and new names: vehicle_local_position (x y z vx vy vz, NED), vehicle_attitude
(q, NED to FRD), vehicle_attitude_setpoint (roll_body pitch_body yaw_body; the collective
``thrust`` of old PX4 or ``-thrust_body[2]`` of new), vehicle_thrust_setpoint (``-xyz[2]``) where
the attitude set-point lacks it, vehicle_status (arming_state 2 = armed, nav_state,
vehicle_type, is_vtol), vehicle_land_detected (landed), battery_status (voltage_v or
voltage_filtered_v), sensor_combined or vehicle_acceleration, actuator_outputs, and the
parameters (MAV_TYPE, SYS_AUTOSTART, THR_MDL_FAC, MPC_THR_HOVER, SYS_MC_EST_GROUP). The time
base is the attitude set-point's.
"""

from __future__ import annotations

import numpy as np

from slflc.core.errors import InputError
from slflc.vehicle import frames
from slflc.vehicle.logs import table
from slflc.vehicle.logs.dataflash import quiet

MAGIC = b"ULog\x01\x12\x35"
ARMED = 2  # vehicle_status.arming_state, in old and new PX4
ESTIMATOR_GROUP = {0: "PX4 INAV", 1: "PX4 LPE", 2: "PX4 EKF2", 3: "PX4 Q estimator"}


def _topic(ulog, *names):
    for name in names:
        for d in ulog.data_list:
            if d.name == name and d.multi_id == 0:
                return d
    return None


def _field(d, *names):
    for n in names:
        if n in d.data:
            return np.asarray(d.data[n], float)
    return None


def read(path) -> table.FlightTable:
    """The ULog at ``path`` as a flight table (see the module's notes)."""
    ulog = _open(path)
    parameters = {k: float(v) for k, v in ulog.initial_parameters.items()}
    status = _topic(ulog, "vehicle_status")
    airframe = _airframe(parameters, status)
    sp = _topic(ulog, "vehicle_attitude_setpoint")
    att = _topic(ulog, "vehicle_attitude")
    pos = _topic(ulog, "vehicle_local_position")
    missing = [n for n, d in (("vehicle_attitude_setpoint", sp), ("vehicle_attitude", att),
                              ("vehicle_local_position", pos)) if d is None or len(d.data["timestamp"]) < 2]
    if missing:
        raise InputError(f"{path}: a ULog without {', '.join(missing)}")
    t_sp = table.check_time(path, "vehicle_attitude_setpoint", sp.data["timestamp"] * 1e-6)
    t_att = table.check_time(path, "vehicle_attitude", att.data["timestamp"] * 1e-6)
    t_pos = table.check_time(path, "vehicle_local_position", pos.data["timestamp"] * 1e-6)
    base = t_sp
    columns = _attitude_columns(base, att, t_att, sp)
    columns["thrust"] = _thrust(path, ulog, base, sp)
    p = {n: table.interpolate(base, t_pos, _field(pos, n)) for n in ("x", "y", "z", "vx", "vy", "vz")}
    columns.update(zip(("x", "y", "z"), table.vectors_ned_to_core(p["x"], p["y"], p["z"])))
    columns.update(zip(("vx", "vy", "vz"), table.vectors_ned_to_core(p["vx"], p["vy"], p["vz"])))
    columns.update(_status_columns(path, ulog, base, status))
    rates = {"vehicle_attitude_setpoint": table.rate_hz(t_sp), "vehicle_attitude": table.rate_hz(t_att),
             "vehicle_local_position": table.rate_hz(t_pos)}
    for name in ("sensor_combined", "vehicle_acceleration", "actuator_outputs"):
        d = _topic(ulog, name)
        if d is not None:
            rates[name] = table.rate_hz(d.data["timestamp"] * 1e-6)
    group = parameters.get("SYS_MC_EST_GROUP")
    estimator = ESTIMATOR_GROUP.get(int(group), "PX4") if group is not None else "PX4 EKF2"
    estimator += " (vehicle_local_position, vehicle_attitude)"
    return table.assemble(path, "PX4 ULog", estimator, base, columns, rates, parameters, airframe,
                          _gyro(ulog))


def _gyro(ulog):
    """sensor_combined's rate gyro (gyro_rad: FRD, rad/s), or None."""
    d = _topic(ulog, "sensor_combined")
    rates = [_field(d, f"gyro_rad[{i}]") for i in range(3)] if d is not None else [None]
    if any(r is None for r in rates) or len(d.data["timestamp"]) < 2:
        return None
    t = d.data["timestamp"] * 1e-6
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], np.stack(rates, axis=1)[keep]


def _open(path):
    from pyulog import ULog

    try:
        with quiet():
            return ULog(str(path))
    except Exception as exc:  # noqa: BLE001 -- pyulog raises anything on a damaged file
        why = "".join(ch for ch in " ".join(str(exc).split()) if 32 <= ord(ch) < 127)[:80]
        raise InputError(f"{path}: not a readable ULog ({why})") from None


def _airframe(parameters: dict, status) -> dict:
    """The airframe from MAV_TYPE and SYS_AUTOSTART, a VTOL by vehicle_status.is_vtol."""
    mav_type = parameters.get("MAV_TYPE")
    evidence = f"MAV_TYPE = {int(mav_type)}" if mav_type is not None else "no MAV_TYPE"
    if "SYS_AUTOSTART" in parameters:
        evidence += f", SYS_AUTOSTART = {int(parameters['SYS_AUTOSTART'])}"
    airframe = table.airframe_of_mav_type(mav_type, evidence, parameters.get("SYS_AUTOSTART"))
    is_vtol = _field(status, "is_vtol") if status is not None else None
    if is_vtol is not None and np.any(is_vtol > 0):
        airframe = {**airframe, "kind": "VTOL", "evidence": evidence + ", vehicle_status.is_vtol"}
    return airframe


def _attitude_columns(base, att, t_att, sp) -> dict:
    """vehicle_attitude (its quaternion as Euler angles) and the set-point's, in the core's frame."""
    q = np.stack([_field(att, f"q[{i}]") for i in range(4)], axis=1)
    euler = np.array([frames.euler_from_quaternion(tuple(r)) if np.all(np.isfinite(r)) else (np.nan,) * 3
                      for r in q])
    roll, pitch, _ = table.angles_ned_to_core(*(table.interpolate(base, t_att, euler[:, i]) for i in range(3)))
    yaw_ned = np.unwrap(euler[:, 2])  # interpolated across the +-pi seam on its unwrapped branch
    yaw = -table.interpolate(base, t_att, yaw_ned)
    roll_cmd, pitch_cmd, yaw_cmd = table.angles_ned_to_core(
        *(_field(sp, n) for n in ("roll_body", "pitch_body", "yaw_body")))
    return {"roll": roll, "pitch": pitch, "yaw": yaw, "roll_cmd": roll_cmd, "pitch_cmd": pitch_cmd,
            "yaw_cmd": yaw_cmd}


def _thrust(path, ulog, base, sp) -> np.ndarray:
    """The collective thrust set-point: ``thrust`` (old), ``thrust_body[2]`` or
    vehicle_thrust_setpoint (new)."""
    thrust = _field(sp, "thrust")
    if thrust is None:
        tz = _field(sp, "thrust_body[2]")
        if tz is not None:
            thrust = -tz
    if thrust is None:
        ts = _topic(ulog, "vehicle_thrust_setpoint")
        if ts is None:
            raise InputError(f"{path}: a ULog without a thrust set-point")
        thrust = table.interpolate(base, ts.data["timestamp"] * 1e-6, -_field(ts, "xyz[2]"))
    return thrust


def _status_columns(path, ulog, base, status) -> dict:
    """Armed, the navigation state, land detection and the battery's voltage, where logged."""
    columns = {}
    if status is not None:
        ts = table.check_time(path, "vehicle_status", status.data["timestamp"] * 1e-6)
        columns["armed"] = (table.hold(base, ts, _field(status, "arming_state"), 0.0).astype(float) == ARMED).astype(float)
        columns["mode"] = table.hold(base, ts, [f"nav_state {int(v)}" for v in _field(status, "nav_state")], "")
    land = _topic(ulog, "vehicle_land_detected")
    if land is not None:
        columns["landed"] = table.hold(base, land.data["timestamp"] * 1e-6, _field(land, "landed"), 1.0).astype(float)
    battery = _topic(ulog, "battery_status")
    if battery is not None:
        volt = _field(battery, "voltage_filtered_v", "voltage_v")
        if volt is not None:
            volt = np.where(volt > 0, volt, np.nan)
            columns["voltage"] = table.interpolate(base, battery.data["timestamp"] * 1e-6, volt)
    return columns

