"""Frame conventions between MAVLink and the core.

MAVLink: local frame NED (x north, y east, z down), body FRD, quaternions (w, x, y, z) rotating
NED into FRD. The core: world x, y horizontal and z up with body FLU (x forward, y left, z up), so
that x_core = x_ned, y_core = -y_ned, z_core = -z_ned. In angles: roll_core = roll_ned,
pitch_core = -pitch_ned, yaw_core = -yaw_ned; body rates (p, -q, -r).
"""

from __future__ import annotations

from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from slflc import _core


def ned_to_core(v):
    """A NED vector in the core's world frame (z up), or back: the map is its own inverse.

    Parameters
    ----------
    v : sequence of float
        (x, y, z).

    Returns
    -------
    tuple of float
        (x, -y, -z).
    """
    return (v[0], -v[1], -v[2])


core_to_ned = ned_to_core  # the map is its own inverse


# Z-Y-X Euler angles <-> quaternion (w, x, y, z) of R = Rz(yaw) Ry(pitch) Rx(roll): the core's one
# implementation of each conversion, through the binding.
quaternion_from_euler = _core.quaternion_from_euler
euler_from_quaternion = _core.euler_from_quaternion


def attitude_core_to_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles of the core (FLU in z-up world) as NED/FRD ones, or back.

    Parameters
    ----------
    roll, pitch, yaw : float
        rad.

    Returns
    -------
    tuple of float
        (roll, -pitch, -yaw).
    """
    return (roll, -pitch, -yaw)


attitude_ned_to_core = attitude_core_to_ned


def rates_frd_to_core(p: float, q: float, r: float) -> tuple[float, float, float]:
    """FRD body rates as the core's FLU ones, or back.

    Parameters
    ----------
    p, q, r : float
        rad/s.

    Returns
    -------
    tuple of float
        (p, -q, -r).
    """
    return (p, -q, -r)


def normalised_thrust(force: float, mass: float, gravity: float, hover_thrust: float) -> float:
    """PX4's linear map from force to normalised thrust: hover_thrust at m g, clamped to [0, 1].

    Parameters
    ----------
    force : float
        Collective thrust (N).
    mass, gravity : float
        kg and m/s^2.
    hover_thrust : float
        The normalised thrust that holds m g.

    Returns
    -------
    float
    """
    return min(1.0, max(0.0, hover_thrust * force / (mass * gravity)))


def force_from_thrust(thrust: float, mass: float, gravity: float, hover_thrust: float) -> float:
    """The inverse of :func:`normalised_thrust`, without its clamp.

    Parameters
    ----------
    thrust : float
        Normalised thrust.
    mass, gravity, hover_thrust : float
        As for :func:`normalised_thrust`.

    Returns
    -------
    float
        Collective thrust (N).
    """
    return thrust / hover_thrust * mass * gravity


def rotate_body_to_ned(q, v):
    """Rotate a body (FRD) vector into NED by the unit quaternion q = (w, x, y, z).

    Parameters
    ----------
    q : sequence of float
        The attitude, rotating NED into FRD (as MAVLink sends it).
    v : sequence of float
        The body-frame vector.

    Returns
    -------
    tuple of float
        The vector in NED.
    """
    w, x, y, z = q
    tx = 2 * (y * v[2] - z * v[1])
    ty = 2 * (z * v[0] - x * v[2])
    tz = 2 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + (y * tz - z * ty),
            v[1] + w * ty + (z * tx - x * tz),
            v[2] + w * tz + (x * ty - y * tx))


def attitude_to_mavlink(roll: float, pitch: float, yaw: float, rates) -> tuple[tuple, tuple]:
    """The core's attitude and body rates as MAVLink sends them (ATTITUDE, ATTITUDE_QUATERNION).

    Parameters
    ----------
    roll, pitch, yaw : float
        Z-Y-X Euler angles of the core (rad).
    rates : sequence of float
        The core's body rates (p, q, r) (rad/s).

    Returns
    -------
    euler : tuple of float
        (roll, pitch, yaw) of the body FRD in NED (rad).
    rates : tuple of float
        FRD body rates (rad/s).
    """
    # both maps are their own inverse
    return attitude_core_to_ned(roll, pitch, yaw), rates_frd_to_core(*rates)


#: The messages :func:`decode_estimate` reads.
ESTIMATE_MESSAGES = ("LOCAL_POSITION_NED", "ODOMETRY", "ATT_POS_MOCAP", "VISION_POSITION_ESTIMATE")


class EstimateMessage(NamedTuple):
    """An estimate message of MAVLink decoded into the core's frames.

    Parameters
    ----------
    position : tuple of float
        m, world frame (z up).
    velocity : tuple of float or None
        m/s, world frame (z up); None where the message carries none.
    quaternion : tuple of float or None
        (w, x, y, z) rotating NED into FRD, as sent; None where the message carries none.
    rates : tuple of float or None
        FRD body rates as sent (rad/s); None where the message carries none.
    stamp : float
        The message's own timestamp (s).
    """

    position: tuple
    velocity: tuple | None
    quaternion: tuple | None
    rates: tuple | None
    stamp: float


def decode_estimate(msg) -> EstimateMessage | None:
    """Decode LOCAL_POSITION_NED, ODOMETRY, ATT_POS_MOCAP or VISION_POSITION_ESTIMATE.

    Parameters
    ----------
    msg : pymavlink message
        Any received message.

    Returns
    -------
    EstimateMessage or None
        Position and velocity in the core's frame (ODOMETRY's body-frame velocity rotated into
        the world first); None for any other kind of message. Values are passed on as they are,
        NaN included: judging them is the caller's business.
    """
    kind = msg.get_type()
    if kind not in ESTIMATE_MESSAGES:
        return None
    position = ned_to_core((msg.x, msg.y, msg.z))
    if kind == "LOCAL_POSITION_NED":
        return EstimateMessage(position, ned_to_core((msg.vx, msg.vy, msg.vz)), None, None,
                               msg.time_boot_ms / 1e3)
    if kind == "ODOMETRY":
        velocity = (msg.vx, msg.vy, msg.vz)
        if msg.child_frame_id == mavlink.MAV_FRAME_BODY_FRD:
            velocity = rotate_body_to_ned(msg.q, velocity)
        return EstimateMessage(position, ned_to_core(velocity), tuple(msg.q),
                               (msg.rollspeed, msg.pitchspeed, msg.yawspeed), msg.time_usec / 1e6)
    if kind == "ATT_POS_MOCAP":
        return EstimateMessage(position, None, tuple(msg.q), None, msg.time_usec / 1e6)
    # VISION_POSITION_ESTIMATE, whose timestamp field is `usec`
    return EstimateMessage(position, None, quaternion_from_euler(msg.roll, msg.pitch, msg.yaw),
                           None, msg.usec / 1e6)

