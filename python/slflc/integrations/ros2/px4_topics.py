"""PX4's uXRCE-DDS bridge topics that slflc uses, by name and px4_msgs type, declared once: the
offboard node subscribes to the ``/fmu/out`` ones and publishes the ``/fmu/in`` ones, the
simulated vehicle does the reverse, and ``scripts/build-px4-msgs`` builds exactly these types.

This module imports nothing (the build script loads it by path, before slflc is installed).
"""

#: /fmu/out: what the vehicle publishes
OUT = {
    "vehicle_odometry": "VehicleOdometry",
    "vehicle_status": "VehicleStatus",
    "vehicle_local_position": "VehicleLocalPosition",
    "vehicle_command_ack": "VehicleCommandAck",
}
#: /fmu/in: what an offboard node publishes
IN = {
    "offboard_control_mode": "OffboardControlMode",
    "vehicle_attitude_setpoint": "VehicleAttitudeSetpoint",
    "trajectory_setpoint": "TrajectorySetpoint",
    "vehicle_command": "VehicleCommand",
}
#: the px4_msgs types to build (each a ``msg/NAME.msg`` of PX4's package)
MESSAGES = tuple(sorted(set(OUT.values()) | set(IN.values())))


def topic(direction: str, name: str, namespace: str = "", version: int = 0) -> str:
    """``/[namespace/]fmu/{in,out}/name[_vN]``, as PX4's bridge names them: a namespace for a
    second vehicle (PX4's ``UXRCE_DDS_NS``), and since PX4 v1.16 the message's version as a
    suffix where its definition declares ``MESSAGE_VERSION`` = N > 0 (version 0: no suffix)."""
    prefix = f"/{namespace.strip('/')}" if namespace.strip("/") else ""
    suffix = f"_v{int(version)}" if version else ""
    return f"{prefix}/fmu/{direction}/{name}{suffix}"


def unversioned(name: str) -> str:
    """A topic's last part without PX4's ``_vN`` suffix (``vehicle_status_v4`` -> ``vehicle_status``)."""
    base, sep, version = name.rpartition("_v")
    return base if sep and version.isdigit() else name
