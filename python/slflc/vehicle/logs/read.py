"""Any flight log by its content: PX4 ULog (its magic bytes), ArduPilot DataFlash (0xA3 0x95), a
ROS 2 bag (a rosbag2 folder, or an MCAP file by its magic), else the CSV of ``slflc fly``."""

from __future__ import annotations

from pathlib import Path

from slflc.core.errors import InputError
from slflc.integrations.ros2 import bag
from slflc.vehicle.logs import dataflash, ros2_bag, slflc_csv, table, ulog


def log_format(path) -> str:
    """"ulog", "dataflash", "ros2bag" or "csv", from the file's first bytes (or the folder's
    rosbag2 files)."""
    if bag.is_bag(path):
        return "ros2bag"
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from None
    if head.startswith(ulog.MAGIC[:4]):
        return "ulog"
    if head.startswith(dataflash.MAGIC):
        return "dataflash"
    return "csv"


def read_flight(path) -> table.FlightTable:
    """The log at ``path`` as one flight table, whatever wrote it."""
    path = Path(path)
    kind = log_format(path)
    if kind == "ulog":
        return ulog.read(path)
    if kind == "dataflash":
        return dataflash.read(path)
    if kind == "ros2bag":
        return ros2_bag.read(path)
    return slflc_csv.read(path)
