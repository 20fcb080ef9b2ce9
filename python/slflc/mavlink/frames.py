"""Frame conventions between MAVLink and the core.

MAVLink: local frame NED (x north, y east, z down), body FRD, quaternions (w, x, y, z) rotating
NED into FRD. The core: world x, y horizontal and z up with body FLU (x forward, y left, z up), so
that x_core = x_ned, y_core = -y_ned, z_core = -z_ned. In angles: roll_core = roll_ned,
pitch_core = -pitch_ned, yaw_core = -yaw_ned; body rates (p, -q, -r).
"""

from __future__ import annotations

from slflc import _core


def ned_to_core(v):
    return (v[0], -v[1], -v[2])


core_to_ned = ned_to_core  # the map is its own inverse


# Z-Y-X Euler angles <-> quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll): the core's one
# implementation of each conversion, through the binding.
quaternion_from_euler = _core.quaternion_from_euler
euler_from_quaternion = _core.euler_from_quaternion


def attitude_core_to_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    return (roll, -pitch, -yaw)


attitude_ned_to_core = attitude_core_to_ned


def rates_frd_to_core(p: float, q: float, r: float) -> tuple[float, float, float]:
    return (p, -q, -r)


def normalised_thrust(force: float, mass: float, gravity: float, hover_thrust: float) -> float:
    """PX4's linear map: hover_thrust at m g, clamped to [0, 1]."""
    return min(1.0, max(0.0, hover_thrust * force / (mass * gravity)))


def force_from_thrust(thrust: float, mass: float, gravity: float, hover_thrust: float) -> float:
    return thrust / hover_thrust * mass * gravity


def rotate_body_to_ned(q, v):
    """Rotate a body (FRD) vector into NED by the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    tx = 2 * (y * v[2] - z * v[1])
    ty = 2 * (z * v[0] - x * v[2])
    tz = 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty),
            v[1] + w * ty + (z * tx - x * tz),
            v[2] + w * tz + (x * ty - y * tx))
