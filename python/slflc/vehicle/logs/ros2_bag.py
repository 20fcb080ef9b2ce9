"""A ROS 2 bag of PX4's topics (as ``slflc ros2 fly --bag`` records, or ``ros2 bag record`` of a
PX4 vehicle) as a flight table: the attitude set-point (``/fmu/in/vehicle_attitude_setpoint``)
gives the time base and the commands, ``vehicle_odometry`` the position, velocity and attitude,
``vehicle_status`` the arming state and mode. Times are the bag's record times (one clock for
every topic, whatever each message's own ``timestamp`` counts from)."""

from __future__ import annotations

import numpy as np

from slflc.core.errors import InputError
from slflc.integrations.ros2 import bag
from slflc.vehicle import frames
from slflc.vehicle.logs import table
from slflc.integrations.ros2 import px4_topics
from slflc.vehicle.ros2 import messages

ARMED = messages.ARMING_STATE_ARMED


def _suffix(topic: str) -> str:
    """The topic's name without its folder and PX4's version suffix (``_vN``)."""
    return px4_topics.unversioned(topic.rsplit("/", 1)[-1])


def read(path) -> table.FlightTable:
    """The bag at ``path`` (a rosbag2 folder or one ``.mcap``) as a flight table."""
    rows = {"vehicle_attitude_setpoint": [], "vehicle_odometry": [], "vehicle_status": []}
    for topic, t, msg in bag.read_messages(path):
        name = _suffix(topic)
        if name in rows and "/fmu/" in topic:
            rows[name].append((t, msg))
    missing = [n for n in ("vehicle_attitude_setpoint", "vehicle_odometry") if len(rows[n]) < 2]
    if missing:
        raise InputError(f"{path}: a ROS 2 bag without {' and '.join(missing)} (/fmu topics)")
    sp, odo = rows["vehicle_attitude_setpoint"], rows["vehicle_odometry"]
    t_sp = table.check_time(path, "vehicle_attitude_setpoint", np.array([t for t, _ in sp]))
    t_odo = table.check_time(path, "vehicle_odometry", np.array([t for t, _ in odo]))
    base = t_sp
    commands = np.array([frames.euler_from_quaternion(tuple(float(v) for v in m.q_d)) for _, m in sp])
    roll_cmd, pitch_cmd, yaw_cmd = table.angles_ned_to_core(*commands.T)
    thrust = np.array([-float(m.thrust_body[2]) for _, m in sp])
    estimates = [messages.decode_vehicle_odometry(m) for _, m in odo]
    position = np.array([e.position for e in estimates])
    velocity = np.array([e.velocity for e in estimates])
    euler = np.array([frames.euler_from_quaternion(e.quaternion) for e in estimates])
    columns = {"roll_cmd": roll_cmd, "pitch_cmd": pitch_cmd, "yaw_cmd": yaw_cmd, "thrust": thrust}
    for i, name in enumerate(("x", "y", "z")):
        columns[name] = table.interpolate(base, t_odo, position[:, i])
        columns[f"v{name}"] = table.interpolate(base, t_odo, velocity[:, i])
    yaw_ned = np.unwrap(euler[:, 2])
    roll, pitch, yaw = table.angles_ned_to_core(table.interpolate(base, t_odo, euler[:, 0]),
                                                table.interpolate(base, t_odo, euler[:, 1]),
                                                table.interpolate(base, t_odo, yaw_ned))
    columns.update(roll=roll, pitch=pitch, yaw=yaw)
    rates = {"vehicle_attitude_setpoint": table.rate_hz(t_sp), "vehicle_odometry": table.rate_hz(t_odo)}
    status = rows["vehicle_status"]
    if status:
        t_st = np.array([t for t, _ in status])
        columns["armed"] = (table.hold(base, t_st, [int(m.arming_state) for _, m in status], 0.0)
                            .astype(float) == ARMED).astype(float)
        columns["mode"] = table.hold(base, t_st, [messages.mode_of_nav_state(m.nav_state) for _, m in status], "")
    airframe = {"kind": "multirotor", "evidence": "PX4 offboard attitude set-points (no airframe in the bag)"}
    return table.assemble(path, "ROS 2 bag", "vehicle_odometry", base, columns, rates, {}, airframe)
