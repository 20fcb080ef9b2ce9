"""``slflc ros2 fly``: the offboard loop of ``slflc fly`` (:class:`~slflc.vehicle.offboard.OffboardLoop`:
the same supervisor, core, failsafes, log and exit codes) on PX4's uXRCE-DDS topics.

In: ``/fmu/out/vehicle_odometry`` (the estimate) or a motion-capture topic
(geometry_msgs/PoseStamped or nav_msgs/Odometry, REP 103), ``/fmu/out/vehicle_status`` (mode,
arming), ``/fmu/out/vehicle_command_ack``. Out: ``/fmu/in/offboard_control_mode`` (attitude) and
``/fmu/in/vehicle_attitude_setpoint`` each cycle, ``/fmu/in/vehicle_command`` to switch modes. All
on PX4's QoS (best effort, transient local, depth 1). Any /fmu/out message counts as the link
being alive, as any MAVLink message does for ``slflc fly``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from slflc.integrations.ros2 import environment, px4_topics
from slflc.integrations.ros2.bag import BagRecorder
from slflc.vehicle import modes
from slflc.vehicle.flight_log import FLIGHT_LOG_TOPIC
from slflc.vehicle.offboard import OffboardLoop
from slflc.vehicle.ros2 import messages
from slflc.vehicle.runtime import RuntimeOptions
from slflc.scenario.schema import Scenario

COMPANION_SYSTEM = 245
COMPANION_COMPONENT = 191   # MAV_COMP_ID_ONBOARD_COMPUTER
READ_CALLBACKS_PER_CYCLE = 1024  # messages handled between two deadlines at most
MOCAP_KINDS = ("pose", "odometry")


@dataclass
class Ros2Options(RuntimeOptions):
    connection: str = "ros2"
    namespace: str = ""                  # PX4's UXRCE_DDS_NS, for a second vehicle
    mocap_topic: str | None = None       # a motion-capture topic instead of vehicle_odometry
    mocap_type: str = "pose"             # "pose" (PoseStamped) or "odometry" (nav_msgs/Odometry)
    bag: str | None = None               # record the flight's topics into this folder (.mcap)


class Ros2OffboardRuntime(OffboardLoop):
    """The offboard loop on PX4's ROS 2 topics."""

    def __init__(self, scenario: Scenario, options: Ros2Options):
        reason = environment.missing()
        if reason is not None:
            raise RuntimeError(reason)
        super().__init__(scenario, options)
        try:
            self.session = environment.Ros2Session("slflc_offboard")
            self.px4 = environment.px4_types()
            self.received = {"odometry": 0, "status": 0, "command_ack": 0, "mocap": 0}
            self.sent = {"setpoints": 0, "commands": 0}
            self.callbacks = 0
            self.bag = BagRecorder(options.bag) if options.bag else None
            if self.bag is not None:
                from std_msgs.msg import String
                self.log.tap_into(lambda line: self.bag.write(FLIGHT_LOG_TOPIC, String(data=line)))
            self._subscribe()
            self._advertise()
        except Exception:
            self.log.close()
            raise

    # ---- topics ------------------------------------------------------------------------------
    def topic(self, direction: str, name: str) -> str:
        if not name:  # the folder of the topics: /[ns/]fmu/out
            return px4_topics.topic(direction, name, self.options.namespace)
        return environment.px4_topic(self.px4, direction, name, self.options.namespace)

    def _subscribe(self) -> None:
        node, qos, px4, o = self.session.node, environment.px4_qos(), self.px4, self.options
        node.create_subscription(px4.VehicleOdometry, self.topic("out", "vehicle_odometry"),
                                 self.on_odometry, qos)
        node.create_subscription(px4.VehicleStatus, self.topic("out", "vehicle_status"),
                                 self.on_status, qos)
        node.create_subscription(px4.VehicleCommandAck, self.topic("out", "vehicle_command_ack"),
                                 self.on_command_ack, qos)
        if o.mocap_topic:
            if o.mocap_type == "odometry":
                from nav_msgs.msg import Odometry as kind
            else:
                from geometry_msgs.msg import PoseStamped as kind
            from rclpy.qos import qos_profile_sensor_data
            node.create_subscription(kind, o.mocap_topic, self.on_mocap, qos_profile_sensor_data)

    def _advertise(self) -> None:
        node, qos, px4 = self.session.node, environment.px4_qos(), self.px4
        self.pub_mode = node.create_publisher(px4.OffboardControlMode,
                                              self.topic("in", "offboard_control_mode"), qos)
        self.pub_attitude = node.create_publisher(px4.VehicleAttitudeSetpoint,
                                                  self.topic("in", "vehicle_attitude_setpoint"), qos)
        self.pub_command = node.create_publisher(px4.VehicleCommand,
                                                 self.topic("in", "vehicle_command"), qos)

    def record(self, topic: str, msg) -> None:
        if self.bag is not None:
            self.bag.write(topic, msg)

    # ---- input -------------------------------------------------------------------------------
    def heard(self) -> None:
        self.last_autopilot_message = time.monotonic()
        self.callbacks += 1

    def on_odometry(self, msg) -> None:
        self.heard()
        self.received["odometry"] += 1
        self.record(self.topic("out", "vehicle_odometry"), msg)
        if not self.options.mocap_topic:  # else the motion-capture topic is the estimate
            self.take_estimate(messages.decode_vehicle_odometry(msg), rates=True)
        else:
            self.take_rates(tuple(float(v) for v in msg.angular_velocity))

    def on_status(self, msg) -> None:
        self.heard()
        self.received["status"] += 1
        self.record(self.topic("out", "vehicle_status"), msg)
        self.take_mode(modes.PX4, messages.mode_of_nav_state(msg.nav_state))

    def on_command_ack(self, msg) -> None:
        self.heard()
        self.received["command_ack"] += 1
        if int(msg.command) == messages.VEHICLE_CMD_DO_SET_MODE:
            self.mode_denied = int(msg.result) != 0

    def on_mocap(self, msg) -> None:
        self.callbacks += 1
        self.received["mocap"] += 1
        self.record(self.options.mocap_topic, msg)
        decode = messages.decode_odometry if self.options.mocap_type == "odometry" else messages.decode_pose
        self.take_estimate(decode(msg), rates=False)

    def read_until(self, deadline: float) -> None:
        """Handle callbacks until `deadline`, within the cycle's budget of messages (so that no
        input rate can starve the loop); then sleep to it."""
        before = self.callbacks
        while True:
            now = time.monotonic()
            if now >= deadline:
                return
            if self.callbacks - before >= READ_CALLBACKS_PER_CYCLE:
                self.loop.read_budget_hits += 1
                time.sleep(max(0.0, deadline - now))
                return
            self.session.spin_once(deadline - now)

    def read_for_estimate(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        stamp = self.estimate.stamp
        while time.monotonic() < deadline and self.signal is None:
            self.session.spin_once(deadline - time.monotonic())
            if self.estimate.stamp != stamp and not (math.isnan(stamp) and math.isnan(self.estimate.stamp)):
                return

    # ---- output ------------------------------------------------------------------------------
    def send_heartbeat(self, now: float) -> None:
        """PX4's ROS 2 offboard has no heartbeat: offboard_control_mode, sent with each set-point,
        is the proof of life."""

    def send_setpoint(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        stamp = self.session.now_us()
        mode = self.px4.OffboardControlMode()
        mode.timestamp, mode.attitude = stamp, True
        setpoint = self.px4.VehicleAttitudeSetpoint()
        q, thrust_body = messages.attitude_setpoint_fields(roll, pitch, yaw, thrust)
        setpoint.timestamp, setpoint.q_d, setpoint.thrust_body = stamp, q, thrust_body
        setpoint.yaw_sp_move_rate = math.nan
        self.pub_mode.publish(mode)
        self.pub_attitude.publish(setpoint)
        self.sent["setpoints"] += 1
        self.record(self.topic("in", "offboard_control_mode"), mode)
        self.record(self.topic("in", "vehicle_attitude_setpoint"), setpoint)

    def request_mode(self, role: str) -> None:
        command = self.px4.VehicleCommand()
        command.timestamp = self.session.now_us()
        command.command = messages.VEHICLE_CMD_DO_SET_MODE
        command.param1, command.param2, command.param3 = messages.set_mode_params(
            modes.role_mode(modes.PX4, role))
        command.target_system, command.target_component = self.options.target_system, 1
        command.source_system, command.source_component = COMPANION_SYSTEM, COMPANION_COMPONENT
        command.from_external = True
        self.pub_command.publish(command)
        self.sent["commands"] += 1
        self.record(self.topic("in", "vehicle_command"), command)

    def preconditions(self, now: float) -> tuple[bool, str | None]:
        return self.autopilot is not None, None

    # ---- what the loop asks of its transport -------------------------------------------------
    def waiting_text(self) -> str:
        return f"waiting for PX4's vehicle_status on {self.topic('out', 'vehicle_status')}"

    def connection_text(self) -> str:
        source = (f"the estimate from {self.options.mocap_topic}" if self.options.mocap_topic
                  else "the estimate from vehicle_odometry")
        return f"connected to PX4 over ROS 2 ({self.topic('out', '')[:-1]}, {source})"

    def transport_counters(self) -> dict:
        return {**{f"ros2_received_{k}": v for k, v in self.received.items()},
                **{f"ros2_sent_{k}": v for k, v in self.sent.items()}}

    def status_note(self, status: str) -> str:
        if self.autopilot is None and not any(self.received.values()):
            status += (f" (nothing heard on {self.topic('out', '')[:-1]}: is the uXRCE-DDS agent "
                       f"running, and {environment.DISCOVERY_VARIABLE} the same on both sides?)")
        return status

    def close_transport(self) -> None:
        if self.bag is not None:
            self.log.tap = None
            self.bag.close()
        self.session.close()
