"""``slflc sitl --ros2``: the simulated vehicle (:class:`~slflc.vehicle.simulated_flight.SimulatedFlight`,
the same vehicle and modes as ``slflc sitl``) on the topics PX4's uXRCE-DDS bridge serves, so that
``slflc ros2 fly`` or a user's own PX4 offboard node flies against it.

Out (``/fmu/out``): vehicle_odometry and vehicle_local_position at the estimate rate,
vehicle_status at 5 Hz and at once on a change, vehicle_command_ack for each command. In
(``/fmu/in``): offboard_control_mode (its stream keeps offboard alive, as PX4's does; which of its
flags is set says whether vehicle_attitude_setpoint or trajectory_setpoint is flown),
vehicle_attitude_setpoint, trajectory_setpoint, vehicle_command (DO_SET_MODE as MAVLink's,
COMPONENT_ARM_DISARM, NAV_TAKEOFF, NAV_LAND, NAV_RETURN_TO_LAUNCH). Real-time clock.
"""

from __future__ import annotations

import gc
import math
import signal
import time
from dataclasses import dataclass

from slflc import _core
from slflc.sim import flight
from slflc.sim.status import COMPLETED
from slflc.integrations.ros2 import environment, px4_topics
from slflc.vehicle import frames
from slflc.vehicle import modes
from slflc.vehicle.link import MAV
from slflc.vehicle.ros2 import messages
from slflc.vehicle.simulated_flight import FORCED_DISARM, Setpoint, SimulatedFlight, SitlOptions
from slflc.scenario.schema import Scenario

STATUS_INTERVAL = 0.2   # s of simulated time between two vehicle_status


@dataclass
class Ros2SitlOptions(SitlOptions):
    connection: str = "ros2"
    namespace: str = ""


class Ros2SimulatedVehicle(SimulatedFlight):
    """The simulated vehicle on PX4's ROS 2 topics."""

    def __init__(self, scenario: Scenario, options: Ros2SitlOptions):
        if options.autopilot != "px4":
            raise ValueError("--ros2: PX4's topics only (--autopilot px4)")
        reason = environment.missing()
        if reason is not None:
            raise RuntimeError(reason)
        super().__init__(scenario, options)
        self.session = environment.Ros2Session("slflc_sitl")
        self.px4 = environment.px4_types()
        self.control_mode = None          # the last offboard_control_mode
        self.attitude_msg = None          # the last vehicle_attitude_setpoint
        self.trajectory_msg = None        # the last trajectory_setpoint
        self.next_status = 0.0
        node, qos, px4 = self.session.node, environment.px4_qos(), self.px4
        topic = lambda d, n: environment.px4_topic(px4, d, n, options.namespace)  # noqa: E731
        self.pubs = {name: node.create_publisher(getattr(px4, kind), topic("out", name), qos)
                     for name, kind in px4_topics.OUT.items()}
        node.create_subscription(px4.OffboardControlMode, topic("in", "offboard_control_mode"),
                                 self.on_control_mode, qos)
        node.create_subscription(px4.VehicleAttitudeSetpoint, topic("in", "vehicle_attitude_setpoint"),
                                 self.on_attitude_setpoint, qos)
        node.create_subscription(px4.TrajectorySetpoint, topic("in", "trajectory_setpoint"),
                                 self.on_trajectory_setpoint, qos)
        node.create_subscription(px4.VehicleCommand, topic("in", "vehicle_command"),
                                 self.on_command, qos)

    def announce_mode(self) -> None:
        self.next_status = 0.0

    # ---- in ------------------------------------------------------------------------------------
    def on_control_mode(self, msg) -> None:
        """The offboard stream: each message refreshes the set-point flown (PX4 keeps the last)."""
        self.control_mode = msg
        self.take_setpoint()

    def on_attitude_setpoint(self, msg) -> None:
        self.attitude_msg = msg
        self.take_setpoint()

    def on_trajectory_setpoint(self, msg) -> None:
        self.trajectory_msg = msg
        self.take_setpoint()

    def take_setpoint(self) -> None:
        c = self.control_mode
        if c is None:
            return
        if c.attitude and self.attitude_msg is not None:
            sp = self.attitude_setpoint(self.attitude_msg)
        elif (c.position or c.velocity or c.acceleration) and self.trajectory_msg is not None:
            sp = self.trajectory_setpoint(self.trajectory_msg)
        else:
            return
        if sp is not None:
            self.setpoint = sp
            self.counters.setpoints += 1

    def attitude_setpoint(self, msg) -> Setpoint | None:
        q = tuple(float(v) for v in msg.q_d)
        thrust = -float(msg.thrust_body[2])
        norm = math.sqrt(sum(v * v for v in q)) if all(math.isfinite(v) for v in q) else math.nan
        if not abs(norm - 1.0) < 1e-3 or not (math.isfinite(thrust) and -0.01 <= thrust <= 1.01):
            self.counters.rejected_setpoints += 1
            return None
        roll, pitch, yaw = frames.attitude_ned_to_core(*frames.euler_from_quaternion(q))
        force = frames.force_from_thrust(max(0.0, min(1.0, thrust)), self.mass, flight.GRAVITY,
                                         self.hover_thrust)
        return Setpoint("attitude", self.vehicle.time, time.monotonic(),
                        command=_core.AttitudeThrustCommand(roll, pitch, yaw, force))

    def trajectory_setpoint(self, msg) -> Setpoint:
        """PX4's trajectory_setpoint: NaN leaves an axis to the others, as PX4 reads it."""
        if self.setpoint is None or self.setpoint.kind != "position":
            self.target = list(self.vehicle.position)
        sp = Setpoint("position", self.vehicle.time, time.monotonic())
        sp.position = list(frames.ned_to_core(tuple(float(v) for v in msg.position)))
        sp.velocity = list(frames.ned_to_core(tuple(float(v) for v in msg.velocity)))
        sp.acceleration = [a if math.isfinite(a) else 0.0
                           for a in frames.ned_to_core(tuple(float(v) for v in msg.acceleration))]
        if math.isfinite(float(msg.yaw)):
            sp.yaw = -float(msg.yaw)
        self.counters.position_setpoints += 1
        return sp

    def on_command(self, msg) -> None:
        if int(msg.target_system) not in (0, self.options.system_id):
            return
        self.counters.commands += 1
        c, p = int(msg.command), (float(msg.param1), float(msg.param2), float(msg.param3))
        if c == messages.VEHICLE_CMD_DO_SET_MODE:
            name = modes.decode_set_mode(modes.PX4, p[1], p[2])
            result = MAV.MAV_RESULT_DENIED if name is None else self.set_mode(name)
        elif c == messages.VEHICLE_CMD_COMPONENT_ARM_DISARM:
            result = self.arm(p[0] > 0.5, p[1] == FORCED_DISARM)
        elif c == messages.VEHICLE_CMD_NAV_TAKEOFF:
            result = self.set_mode("takeoff") if self.armed and self.landed else MAV.MAV_RESULT_DENIED
        elif c == messages.VEHICLE_CMD_NAV_LAND:
            result = self.set_mode("land")
        elif c == messages.VEHICLE_CMD_NAV_RETURN_TO_LAUNCH:
            result = self.set_mode("rtl")
        else:
            result = MAV.MAV_RESULT_UNSUPPORTED
            self.counters.unsupported_commands += 1
            self.event(f"vehicle_command {c} is not supported")
        ack = self.px4.VehicleCommandAck()
        ack.timestamp, ack.command, ack.result = self.stamp_us(), c, int(result)
        ack.target_system, ack.target_component = int(msg.source_system), int(msg.source_component)
        ack.from_external = False
        self.pubs["vehicle_command_ack"].publish(ack)

    # ---- out -----------------------------------------------------------------------------------
    def stamp_us(self) -> int:
        return int(round(self.vehicle.time * 1e6))

    def publish(self) -> None:
        e = self.vehicle.estimate()
        stamp = self.stamp_us()
        pos, vel = frames.core_to_ned(e.position), frames.core_to_ned(e.velocity)
        euler, rates = frames.attitude_to_mavlink(e.roll, e.pitch, e.yaw, e.rates)
        odometry = self.px4.VehicleOdometry()
        odometry.timestamp = odometry.timestamp_sample = stamp
        odometry.pose_frame, odometry.velocity_frame = 1, 1  # NED
        odometry.position, odometry.velocity = pos, vel
        odometry.q = tuple(frames.quaternion_from_euler(*euler))
        odometry.angular_velocity = rates
        self.pubs["vehicle_odometry"].publish(odometry)
        local = self.px4.VehicleLocalPosition()
        local.timestamp = local.timestamp_sample = stamp
        local.x, local.y, local.z = pos
        local.vx, local.vy, local.vz = vel
        local.heading = euler[2]
        local.xy_valid = local.z_valid = local.v_xy_valid = local.v_z_valid = all(
            math.isfinite(v) for v in pos + vel)
        self.pubs["vehicle_local_position"].publish(local)
        if self.vehicle.time >= self.next_status:
            self.next_status = self.vehicle.time + STATUS_INTERVAL
            self.publish_status(stamp)

    def publish_status(self, stamp: int) -> None:
        status = self.px4.VehicleStatus()
        status.timestamp = stamp
        status.nav_state = status.nav_state_user_intention = messages.NAV_STATE_OF.get(self.mode, 2)
        status.arming_state = messages.ARMING_STATE_ARMED if self.armed else 1
        status.system_id, status.component_id = self.options.system_id, 1
        status.pre_flight_checks_pass = True
        self.pubs["vehicle_status"].publish(status)

    # ---- the loop ------------------------------------------------------------------------------
    def run(self) -> tuple[str, int]:
        """Serve in real time until the duration, a signal or a crash; returns (status, exit code)."""
        o = self.options
        end = o.duration if o.duration is not None else math.inf
        stopped: list[str] = []
        handlers = {s: signal.signal(s, lambda n, f: stopped.append(signal.Signals(n).name))
                    for s in (signal.SIGINT, signal.SIGTERM)}
        gc.collect()
        gc.freeze()  # no full pass of the collector over what was set up, mid-flight
        next_wall = time.monotonic()
        self.publish()
        try:
            while self.vehicle.time < end:
                if stopped:
                    return f"stopped by {stopped[0]} at t = {self.vehicle.time:.2f} s", COMPLETED
                next_wall += self.period / o.speed
                while (remaining := next_wall - time.monotonic()) > 0 and not stopped:
                    self.session.spin_once(remaining)
                next_wall, ended = self.fly_period(end, next_wall, remaining)
                if ended is not None:
                    return ended
            return f"completed: reached {end:g} s", COMPLETED
        finally:
            gc.unfreeze()  # the set-up is the collector's again (rclpy's teardown needs it)
            for sig, handler in handlers.items():
                signal.signal(sig, handler)
            self.session.close()
