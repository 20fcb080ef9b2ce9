"""ROS 2 bags (rosbag2, MCAP storage) written and read without a ROS install, by rosbags.

:class:`BagRecorder` takes rclpy messages as they are sent or received and stores them as
rosbag2 does (CDR, with each type's definition in the file, so that any reader can decode them
without px4_msgs). :func:`read_messages` decodes a bag (a folder with ``metadata.yaml``, or a
lone ``.mcap``) from the definitions it carries.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from slflc.core.errors import InputError

MCAP_MAGIC = b"\x89MCAP0\r\n"


def ros_type_name(msg) -> str:
    """``pkg/msg/Name`` of an rclpy message."""
    module = type(msg).__module__.split(".")
    return f"{module[0]}/msg/{type(msg).__name__}"


def message_definition(type_name: str) -> str:
    """The ``.msg`` text of a type, from the installed package's share folder."""
    package, _, name = type_name.split("/")
    roots = [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots.append(Path(sys.prefix) / "share")
    for root in roots:
        path = root / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise InputError(f"bag: no definition of {type_name} (no {package}/msg/{name}.msg under "
                     f"{', '.join(str(r) for r in roots)})")


class BagRecorder:
    """A rosbag2 folder (MCAP storage) written as the flight goes; timestamps are the host's
    clock (ns since the epoch), as ros2 bag records. The caller's thread only serialises and
    queues each message; a thread of its own writes (and compresses) the file, so that the
    control loop never waits on the disk (writing in the loop stalled it up to 100 ms)."""

    def __init__(self, folder):
        import queue
        import threading

        from rosbags.rosbag2 import StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
        self.folder = Path(folder)
        if self.folder.exists():
            raise InputError(f"--bag: {self.folder} exists (a bag is written into a new folder)")
        self.typestore = get_typestore(Stores.ROS2_KILTED)
        self.writer = Writer(self.folder, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.connections: dict[str, object] = {}
        self.count = 0
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._write_queued, name="bag-writer", daemon=True)
        self.thread.start()

    def connection(self, topic: str, msg):
        conn = self.connections.get(topic)
        if conn is None:
            from rosbags.typesys import get_types_from_msg
            name = ros_type_name(msg)
            if name not in self.typestore.fielddefs:
                self.typestore.register(get_types_from_msg(message_definition(name), name))
            conn = self.connections[topic] = self.writer.add_connection(topic, name, typestore=self.typestore)
        return conn

    def write(self, topic: str, msg) -> None:
        from rclpy.serialization import serialize_message
        self.queue.put((topic, msg, time.time_ns(), serialize_message(msg)))
        self.count += 1

    def _write_queued(self) -> None:
        while (item := self.queue.get()) is not None:
            topic, msg, stamp, raw = item
            self.writer.write(self.connection(topic, msg), stamp, raw)

    def close(self) -> None:
        self.queue.put(None)
        self.thread.join()
        self.writer.close()


def is_bag(path) -> bool:
    """A rosbag2 folder (``metadata.yaml`` and ``.mcap`` files) or a lone ``.mcap`` file."""
    path = Path(path)
    if path.is_dir():
        return (path / "metadata.yaml").is_file() or any(path.glob("*.mcap"))
    try:
        with open(path, "rb") as f:
            return f.read(len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False


def read_messages(path):
    """``(topic, log time in s, message)`` for every message of the bag, in time order; the
    messages are decoded from the definitions the bag carries (whatever the folder is named:
    rosbags would take a ``.bag`` suffix for ROS 1)."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore
    path = Path(path)
    try:
        with Reader(path) as reader:
            typestore = get_typestore(Stores.ROS2_KILTED)
            for c in reader.connections:
                if c.msgtype not in typestore.fielddefs and c.msgdef.data:
                    parse = get_types_from_idl if c.msgdef.format.name == "IDL" else get_types_from_msg
                    typestore.register(parse(c.msgdef.data, c.msgtype) if parse is get_types_from_msg
                                       else parse(c.msgdef.data))
            for connection, stamp, raw in reader.messages():
                yield connection.topic, stamp * 1e-9, typestore.deserialize_cdr(raw, connection.msgtype)
    except InputError:
        raise
    except Exception as exc:  # noqa: BLE001 -- rosbags raises its own errors on a damaged bag
        why = " ".join(str(exc).split())[:100]
        raise InputError(f"{path}: not a readable ROS 2 bag ({type(exc).__name__}: {why})") from None
