"""PX4's ROS 2 messages in the core's frames, and back: the same conversions as the MAVLink side
(:mod:`slflc.vehicle.frames`), so that the same estimate gives the same numbers on both.

PX4's topics are NED / FRD like MAVLink. A motion-capture topic (geometry_msgs/PoseStamped,
nav_msgs/Odometry) follows ROS's REP 103: world ENU, body FLU.
"""

from __future__ import annotations

import math

from slflc.vehicle import frames
from slflc.vehicle import modes

# px4_msgs VehicleStatus.nav_state -> the mode names of slflc.vehicle.modes
NAV_STATES = {0: "manual", 1: "altctl", 2: "posctl", 3: "mission", 4: "loiter", 5: "rtl",
              6: "posctl_slow", 10: "acro", 13: "termination", 14: "offboard", 15: "stabilized",
              17: "takeoff", 18: "land", 20: "precland", 21: "orbit"}
NAV_STATE_OF = {name: number for number, name in NAV_STATES.items()}
ARMING_STATE_ARMED = 2
VEHICLE_CMD_DO_SET_MODE = 176
VEHICLE_CMD_COMPONENT_ARM_DISARM = 400
VEHICLE_CMD_NAV_LAND = 21
VEHICLE_CMD_NAV_TAKEOFF = 22
VEHICLE_CMD_NAV_RETURN_TO_LAUNCH = 20
VELOCITY_FRAME_BODY_FRD = 3


def mode_of_nav_state(nav_state: int) -> str:
    return NAV_STATES.get(int(nav_state), f"px4:nav_state {int(nav_state)}")


def set_mode_params(name: str) -> tuple[float, float, float]:
    """VEHICLE_CMD_DO_SET_MODE's param1..3 for a PX4 mode (as MAVLink's DO_SET_MODE)."""
    custom = modes.custom_mode(modes.PX4, name)
    return 1.0, float((custom >> 16) & 0xFF), float((custom >> 24) & 0xFF)


def floats(values) -> tuple:
    return tuple(float(v) for v in values)


def decode_vehicle_odometry(msg) -> frames.EstimateMessage:
    """px4_msgs/VehicleOdometry (NED, FRD) as MAVLink's ODOMETRY decodes: position, velocity in
    the world (a body-frame velocity rotated first), the quaternion and FRD rates as sent, and
    the sample's own time."""
    q = floats(msg.q)
    velocity = floats(msg.velocity)
    if int(msg.velocity_frame) == VELOCITY_FRAME_BODY_FRD:
        velocity = frames.rotate_body_to_ned(q, velocity)
    stamp_us = int(msg.timestamp_sample) or int(msg.timestamp)
    return frames.EstimateMessage(frames.ned_to_core(floats(msg.position)), frames.ned_to_core(velocity),
                                  q, floats(msg.angular_velocity), stamp_us / 1e6)


def enu_flu_to_ned_frd(q_enu) -> tuple:
    """A REP 103 attitude (x, y, z, w of body FLU in world ENU) as the (w, x, y, z) quaternion of
    body FRD in NED that PX4 and MAVLink use."""
    x, y, z, w = q_enu
    # R_ned_frd = P R_enu_flu D with P swapping x, y and negating z, D = diag(1, -1, -1)
    r = _matrix((w, x, y, z))
    p = ((0, 1, 0), (1, 0, 0), (0, 0, -1))
    d = (1, -1, -1)
    m = [[sum(p[i][k] * r[k][j] for k in range(3)) * d[j] for j in range(3)] for i in range(3)]
    roll = math.atan2(m[2][1], m[2][2])
    pitch = -math.asin(max(-1.0, min(1.0, m[2][0])))
    yaw = math.atan2(m[1][0], m[0][0])
    return tuple(frames.quaternion_from_euler(roll, pitch, yaw))


def _matrix(q) -> tuple:
    w, x, y, z = q
    return ((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
            (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
            (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)))


def enu_to_ned(v) -> tuple:
    return (v[1], v[0], -v[2])


def stamp_of(header) -> float:
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def decode_pose(msg) -> frames.EstimateMessage:
    """geometry_msgs/PoseStamped (REP 103): position and attitude; the velocity is left to the
    filtered difference of positions, as for MAVLink's ATT_POS_MOCAP."""
    p, o = msg.pose.position, msg.pose.orientation
    q = enu_flu_to_ned_frd((o.x, o.y, o.z, o.w))
    return frames.EstimateMessage(frames.ned_to_core(enu_to_ned((p.x, p.y, p.z))), None, q, None,
                                  stamp_of(msg.header))


def decode_odometry(msg) -> frames.EstimateMessage:
    """nav_msgs/Odometry (REP 103): pose in the world, twist in the body (child) frame."""
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    q = enu_flu_to_ned_frd((o.x, o.y, o.z, o.w))
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    velocity = frames.rotate_body_to_ned(q, (v.x, -v.y, -v.z))  # FLU -> FRD, then into NED
    return frames.EstimateMessage(frames.ned_to_core(enu_to_ned((p.x, p.y, p.z))),
                                  frames.ned_to_core(velocity), q, (w.x, -w.y, -w.z),
                                  stamp_of(msg.header))


def attitude_setpoint_fields(roll: float, pitch: float, yaw: float, thrust: float) -> tuple:
    """(q_d, thrust_body) of px4_msgs/VehicleAttitudeSetpoint for a core command: the quaternion
    MAVLink's SET_ATTITUDE_TARGET carries, and the normalised thrust along body -z (FRD)."""
    q = frames.quaternion_from_euler(*frames.attitude_core_to_ned(roll, pitch, yaw))
    return tuple(q), (0.0, 0.0, -thrust)
