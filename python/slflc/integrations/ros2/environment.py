"""rclpy and px4_msgs for slflc: localhost-only discovery, PX4's QoS, a context of our own.

Fast DDS's default discovery multicasts on every interface; slflc's processes keep to the loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``) unless the user set the variable themselves.
"""

from __future__ import annotations

import importlib
import os

from slflc.integrations.ros2 import px4_topics

DISCOVERY_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
INSTALL_HINT = ('pip install "slflc[ros2]", then scripts/build-px4-msgs (docs/ros2.md)')


def keep_discovery_local() -> None:
    """Discovery on the loopback only, unless the user chose otherwise (before rclpy starts)."""
    os.environ.setdefault(DISCOVERY_VARIABLE, "LOCALHOST")


def missing() -> str | None:
    """Why slflc's ROS 2 side cannot run here (rclpy or px4_msgs absent), or None."""
    keep_discovery_local()
    try:
        importlib.import_module("rclpy")
    except ImportError as exc:
        return f"rclpy is not installed ({exc}); {INSTALL_HINT}"
    try:
        msg = importlib.import_module("px4_msgs.msg")
    except ImportError as exc:
        return f"px4_msgs is not importable ({exc}); {INSTALL_HINT}"
    absent = [name for name in px4_topics.MESSAGES if not hasattr(msg, name)]
    if absent:
        return f"px4_msgs lacks {', '.join(absent)}; rebuild it with scripts/build-px4-msgs"
    return None


def px4_types():
    """The px4_msgs.msg module (import it after :func:`missing` said None)."""
    return importlib.import_module("px4_msgs.msg")


def px4_topic(px4, direction: str, name: str, namespace: str = "") -> str:
    """The topic PX4's bridge uses for ``name`` (a key of px4_topics.OUT or IN), versioned as the
    px4_msgs type at hand declares (its ``MESSAGE_VERSION``; older px4_msgs have none)."""
    kind = (px4_topics.OUT if direction == "out" else px4_topics.IN)[name]
    version = int(getattr(getattr(px4, kind), "MESSAGE_VERSION", 0) or 0)
    return px4_topics.topic(direction, name, namespace, version)


def invalid_name(value: str, kind: str) -> str | None:
    """Why ``value`` is no valid ROS 2 ``kind`` ("namespace" or "topic") name, or None (rclpy's
    rules; None too where rclpy is missing: the command refuses for that)."""
    try:
        if kind == "namespace":
            from rclpy.validate_namespace import validate_namespace as validate
            value = "/" + value.strip("/") if value.strip("/") else "/"
        else:  # as the node will use it: a relative name under the root namespace
            from rclpy.validate_full_topic_name import validate_full_topic_name as validate
            value = value if value.startswith("/") else "/" + value
    except ImportError:
        return None
    try:
        validate(value)
    except Exception as exc:  # noqa: BLE001 -- rclpy's Invalid*NameException
        return " ".join(str(exc).split())[:160]
    return None


def px4_qos():
    """PX4's QoS for the /fmu topics: best effort, transient local, keep last 1."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL,
                      history=HistoryPolicy.KEEP_LAST, depth=1)


class Ros2Session:
    """One rclpy context, node and executor, apart from any other in the process; rclpy's own
    signal handlers are not installed (the caller handles SIGINT and SIGTERM)."""

    def __init__(self, name: str):
        keep_discovery_local()
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        self.context = rclpy.Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout: float) -> None:
        self.executor.spin_once(timeout_sec=max(0.0, timeout))

    def now_us(self) -> int:
        """The node's clock in microseconds, as PX4's messages stamp ``timestamp``."""
        return self.node.get_clock().now().nanoseconds // 1000

    def close(self) -> None:
        try:
            self.executor.remove_node(self.node)
            self.node.destroy_node()
        finally:
            self.context.try_shutdown()
