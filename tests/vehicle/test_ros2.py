"""slflc on PX4's ROS 2 topics: `slflc ros2 fly` against `slflc sitl --ros2` in two processes, the
failsafes, a plain rclpy client written as a PX4 user writes one, the commands bit-identical to
the MAVLink runtime's, and bags that round-trip.

Needs rclpy and the px4_msgs types (`pip install "slflc[ros2]"`, then scripts/build-px4-msgs,
which takes px4_msgs from $SLFLC_PX4_MSGS or ../shared/px4_msgs); skipped, with the reason, where
they are missing. Every process keeps ROS 2 discovery on the loopback, on a domain of its own.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from slflc.integrations.ros2 import environment
from slflc.sim import flight
from slflc.vehicle import flight_log

from loopback import check_failsafe, ends_with_the_tests, hover_scenario, wait_for

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
# a domain of this test run's own, so that two runs on one machine never hear each other
os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
MISSING = environment.missing()
pytestmark = [pytest.mark.ros2,
              pytest.mark.skipif(MISSING is not None, reason=f"ROS 2 side unavailable: {MISSING}")]

# the tracking comparison's 8-shape; the estimate's timeout widened from 0.2 s so that a stall of
# this shared 2-core host does not end one of the two flights (the failsafes' timing has tests
# of its own below)
EIGHT = ('name = "eight"\nduration = 20.0\n[trajectory]\nkind = "figure_eight"\n'
         'center = [0.0, 0.0, 1.5]\n[flight]\nestimate_timeout = 0.5\n')


def _as_the_autopilot():
    """The simulated vehicle stands for the autopilot, a computer of its own: on this one it is
    not starved by the host's load (nice -10 where allowed), as the flight runtime is not."""
    ends_with_the_tests()
    try:
        os.nice(-10)
    except OSError:
        pass


def slflc(*args) -> subprocess.Popen:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "slflc.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env,
                            preexec_fn=_as_the_autopilot if args[:1] == ("sitl",) else ends_with_the_tests)


def offboard_for(log, seconds, timeout=30.0) -> bool:
    def ready():
        try:
            frame = flight_log.read_log(log)
        except Exception:  # noqa: BLE001 -- not written yet
            return False
        active = frame[frame["phase"] == "offboard"]
        return len(active) > 0 and active["time"].max() >= seconds
    return wait_for(ready, timeout)


def tracking_error(log) -> float:
    frame = flight_log.read_log(log)
    return flight.metrics(flight_log.response_from_log(frame, "flight"))["mean_euclidean_error_m"]


def fly_pair(processes, scenario, log, *, ros2: bool, fly_args=(), sitl_args=()):
    if ros2:
        sitl = slflc("sitl", scenario, "--ros2", *sitl_args)
        processes.append(sitl)
        fly = slflc("ros2", "fly", scenario, "--log", str(log), *fly_args)
    else:
        from loopback import free_port
        port = free_port()
        sitl = slflc("sitl", scenario, "--connection", f"udpout:127.0.0.1:{port}", *sitl_args)
        processes.append(sitl)
        fly = slflc("fly", scenario, "--connection", f"udpin:127.0.0.1:{port}", "--log", str(log),
                    *fly_args)
    processes.append(fly)
    return sitl, fly


def test_the_node_flies_the_eight_as_the_mavlink_runtime_does(tmp_path, processes):
    """The same 20 s 8-shape flown over ROS 2 and over MAVLink: the mean tracking error within
    10 % (the same core and supervisor; only the transport differs)."""
    scenario = tmp_path / "eight.toml"
    scenario.write_text(EIGHT)
    errors = {}
    for ros2 in (True, False):
        log = tmp_path / f"{'ros2' if ros2 else 'mavlink'}.csv"
        sitl, fly = fly_pair(processes, str(scenario), log, ros2=ros2)
        out, _ = fly.communicate(timeout=90)
        assert fly.returncode == 0, out
        assert out.count("completed") >= 1, out
        sitl.send_signal(signal.SIGTERM)
        sitl.wait(timeout=10)
        frame = flight_log.read_log(log)
        assert frame[frame["phase"] == "offboard"]["time"].max() >= 19.9
        errors[ros2] = tracking_error(log)
    print(f"mean tracking error: ROS 2 {errors[True]:.4f} m, MAVLink {errors[False]:.4f} m")
    assert errors[True] == pytest.approx(errors[False], rel=0.10), errors
    assert errors[True] < 0.2, errors


def test_the_failsafe_fires_within_a_quarter_second_on_a_stopped_vehicle(tmp_path, processes):
    log = tmp_path / "cut.csv"
    sitl, fly = fly_pair(processes, hover_scenario(tmp_path), log, ros2=True)
    assert offboard_for(log, 1.0), "never flew offboard"
    os.kill(sitl.pid, signal.SIGSTOP)  # every /fmu/out topic goes silent
    check_failsafe(fly, log, time.time())


def test_the_failsafe_fires_within_a_quarter_second_on_lost_odometry(tmp_path, processes):
    """The estimate from a motion-capture topic (PoseStamped, REP 103) that this test publishes;
    it stops while the vehicle goes on publishing its status: the estimate's timeout fires, not
    the link's."""
    import threading

    from geometry_msgs.msg import PoseStamped

    session = environment.Ros2Session("test_mocap")
    publisher = session.node.create_publisher(PoseStamped, "/test/mocap/pose", 1)
    stop = threading.Event()

    def publish():
        while not stop.is_set():
            msg = PoseStamped()
            now = session.node.get_clock().now().to_msg()
            msg.header.stamp, msg.header.frame_id = now, "world"
            msg.pose.position.z = 1.5  # ENU: where the vehicle hovers
            # body x to the north (yaw 0 in NED) is a 90 deg turn from ENU's x (east)
            msg.pose.orientation.w = msg.pose.orientation.z = math.sqrt(0.5)
            publisher.publish(msg)
            time.sleep(0.01)

    thread = threading.Thread(target=publish, daemon=True)
    thread.start()
    try:
        log = tmp_path / "mocap.csv"
        _, fly = fly_pair(processes, hover_scenario(tmp_path), log, ros2=True,
                          fly_args=("--mocap-topic", "/test/mocap/pose"))
        assert offboard_for(log, 1.0), "never flew offboard"
        frame = flight_log.read_log(log)
        active = frame[frame["phase"] == "offboard"]
        assert np.allclose(active[["x", "y", "z"]].to_numpy(), (0.0, 0.0, 1.5), atol=1e-6)  # the pose's
        assert np.allclose(active["yaw"], 0.0, atol=1e-6)
        stop.set()
        check_failsafe(fly, log, time.time())
    finally:
        stop.set()
        thread.join()
        session.close()


PX4_USER_CLIENT = textwrap.dedent('''
    # A PX4 offboard client as PX4's ROS 2 guide writes one: arm, switch to offboard, fly to a
    # position set-point with trajectory_setpoint; nothing of slflc.
    import os, sys, time
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy, HistoryPolicy
    from px4_msgs.msg import OffboardControlMode, TrajectorySetpoint, VehicleCommand, VehicleLocalPosition, VehicleStatus

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    rclpy.init()
    node = Node("px4_user")
    qos = QoSProfile(reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST, depth=1)

    def versioned(topic, kind):
        # PX4 v1.16+: a message that declares MESSAGE_VERSION = N > 0 is on TOPIC_vN
        version = getattr(kind, "MESSAGE_VERSION", 0)
        return f"{topic}_v{version}" if version else topic

    mode_pub = node.create_publisher(OffboardControlMode, versioned("/fmu/in/offboard_control_mode", OffboardControlMode), qos)
    sp_pub = node.create_publisher(TrajectorySetpoint, versioned("/fmu/in/trajectory_setpoint", TrajectorySetpoint), qos)
    cmd_pub = node.create_publisher(VehicleCommand, versioned("/fmu/in/vehicle_command", VehicleCommand), qos)
    state = {}
    node.create_subscription(VehicleLocalPosition, versioned("/fmu/out/vehicle_local_position", VehicleLocalPosition),
                             lambda m: state.update(pos=m), qos)
    node.create_subscription(VehicleStatus, versioned("/fmu/out/vehicle_status", VehicleStatus),
                             lambda m: state.update(status=m), qos)

    def command(c, p1=0.0, p2=0.0):
        m = VehicleCommand(command=c, param1=p1, param2=p2, target_system=1, target_component=1,
                           source_system=1, source_component=1, from_external=True)
        m.timestamp = node.get_clock().now().nanoseconds // 1000
        cmd_pub.publish(m)

    target = [1.0, -0.5, -2.5]  # NED: north 1 m, west 0.5 m, 2.5 m up
    start, n = time.monotonic(), 0
    while time.monotonic() - start < 20.0:
        now = node.get_clock().now().nanoseconds // 1000
        mode_pub.publish(OffboardControlMode(timestamp=now, position=True))
        sp_pub.publish(TrajectorySetpoint(timestamp=now, position=target, velocity=[float("nan")] * 3,
                                          acceleration=[float("nan")] * 3, yaw=0.0))
        s, p = state.get("status"), state.get("pos")
        engaged = s is not None and s.nav_state == VehicleStatus.NAVIGATION_STATE_OFFBOARD \
            and s.arming_state == VehicleStatus.ARMING_STATE_ARMED
        if n >= 10 and n % 10 == 0 and not engaged:  # after a second of set-points, until engaged
            command(VehicleCommand.VEHICLE_CMD_DO_SET_MODE, 1.0, 6.0)
            command(VehicleCommand.VEHICLE_CMD_COMPONENT_ARM_DISARM, 1.0)
        n += 1
        rclpy.spin_once(node, timeout_sec=0.05)
        if n > 20 and s is not None and p is not None and s.nav_state == VehicleStatus.NAVIGATION_STATE_OFFBOARD \\
                and s.arming_state == VehicleStatus.ARMING_STATE_ARMED \\
                and sum((a - b) ** 2 for a, b in zip((p.x, p.y, p.z), target)) ** 0.5 < 0.15:
            print(f"reached {p.x:.3f} {p.y:.3f} {p.z:.3f} in offboard after {time.monotonic() - start:.1f} s")
            sys.exit(0)
    print("not reached", state.get("pos"), getattr(state.get("status"), "nav_state", None))
    sys.exit(1)
''')


def test_a_plain_px4_user_client_arms_switches_to_offboard_and_flies(tmp_path, processes):
    sitl = slflc("sitl", hover_scenario(tmp_path), "--ros2", "--on-ground")
    processes.append(sitl)
    script = tmp_path / "px4_user.py"
    script.write_text(PX4_USER_CLIENT)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    client = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                            timeout=60, env=env)
    assert client.returncode == 0, client.stdout + client.stderr
    assert "reached" in client.stdout
    sitl.send_signal(signal.SIGTERM)
    out, _ = sitl.communicate(timeout=10)
    assert "armed" in out and "mode posctl -> offboard" in out, out


def test_the_bag_round_trips_into_report_and_identify(tmp_path, processes):
    """`--bag` records the flight; its flight_log topic reads back as the CSV log, line for line,
    its PX4 topics as a flight table, and `slflc report` and `slflc identify` accept it."""
    log, bag = tmp_path / "flight.csv", tmp_path / "bag"
    # a hover, with the estimate's timeout widened as above, long enough for identify (20 s
    # airborne after 1 s is trimmed from each end: the same rule as for an autopilot's log)
    scenario = tmp_path / "hover.toml"
    scenario.write_text('name = "hover"\nduration = 24.0\n[trajectory]\nkind = "hover"\n'
                        'center = [0.0, 0.0, 1.5]\n[flight]\nestimate_timeout = 0.5\n')
    scenario = str(scenario)
    sitl, fly = fly_pair(processes, scenario, log, ros2=True, fly_args=("--bag", str(bag)))
    out, _ = fly.communicate(timeout=60)
    assert fly.returncode == 0, out
    sitl.send_signal(signal.SIGTERM)
    from slflc.vehicle.logs.read import log_format, read_flight
    assert log_format(bag) == "ros2bag" and log_format(log) == "csv"
    csv, bagged = flight_log.read_log(log), flight_log.read_log(bag)
    assert csv.equals(bagged)
    table = read_flight(bag)
    assert table.source == "ROS 2 bag"
    assert len(table.frame) >= 0.9 * len(csv[csv["phase"] == "offboard"])
    # the estimate in the bag's odometry is the one the log stepped on: at 1.5 m, hovering
    assert np.nanmedian(table.frame["z"]) == pytest.approx(1.5, abs=0.1)
    report = subprocess.run([sys.executable, "-m", "slflc.cli", "report", str(bag), "--out",
                             str(tmp_path / "report")], capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stdout + report.stderr
    assert (tmp_path / "report" / "summary.json").is_file()
    identify = subprocess.run([sys.executable, "-m", "slflc.cli", "identify", str(bag), "--scenario",
                               scenario, "--out", str(tmp_path / "identified")],
                              capture_output=True, text=True, timeout=300)
    assert identify.returncode == 0, identify.stdout + identify.stderr
    assert (tmp_path / "identified" / "scenario.toml").is_file()


def test_commands_are_bit_identical_to_the_mavlink_runtimes(tmp_path):
    """The same estimates, as MAVLink ODOMETRY and as px4_msgs VehicleOdometry (float32 fields
    with the same values), give the same set-points to the bit: quaternion and thrust."""
    from pymavlink.dialects.v20 import common as mavlink

    from slflc.scenario.schema import Scenario
    from slflc.vehicle import modes
    from slflc.vehicle.controlled_flight import ControlledFlight
    from slflc.vehicle.ros2.node import Ros2OffboardRuntime, Ros2Options
    from slflc.vehicle.runtime import OffboardRuntime, RuntimeOptions

    scenario = Scenario()
    mav_rt = OffboardRuntime(scenario, RuntimeOptions(connection="udpin:127.0.0.1:0",
                                                      log_path=str(tmp_path / "m.csv"), quiet=True))
    ros_rt = Ros2OffboardRuntime(scenario, Ros2Options(log_path=str(tmp_path / "r.csv"), quiet=True))
    sent = {"mavlink": [], "ros2": []}
    mav_rt.link.send = lambda msg: sent["mavlink"].append(msg)
    ros_rt.pub_attitude.publish = lambda msg: sent["ros2"].append(msg)
    ros_rt.pub_mode.publish = lambda msg: None
    mav = mavlink.MAVLink(None)
    px4 = environment.px4_types()
    rng = np.random.default_rng(3)
    try:
        states = {rt: ControlledFlight(rt) for rt in (mav_rt, ros_rt)}
        for rt in (mav_rt, ros_rt):
            rt.take_mode(modes.PX4, "offboard")
        for k in range(300):
            t_us = 5_000_000 + 10_000 * k + int(rng.integers(0, 3000))
            pos = np.float32([0.2 * math.sin(k / 40), -0.1 * math.cos(k / 30), -1.5 + 0.05 * math.sin(k / 20)])
            vel = np.float32([0.2 / 40 * 100 * math.cos(k / 40), 0.1 / 30 * 100 * math.sin(k / 30), 0.0])
            yaw = 0.1 * math.sin(k / 50)
            q = np.float32([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
            rates = np.float32(rng.normal(0, 0.05, 3))
            mav_msg = mav.odometry_encode(t_us, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_LOCAL_NED,
                                          *pos, q, *vel, *rates, [math.nan] * 21, [math.nan] * 21)
            mav_rt.take_autopilot([mavlink.MAVLink(None).decode(bytearray(mav_msg.pack(mav)))])
            odo = px4.VehicleOdometry(timestamp=t_us, timestamp_sample=t_us, pose_frame=1, velocity_frame=1,
                                      position=pos, q=q, velocity=vel, angular_velocity=rates)
            ros_rt.on_odometry(odo)
            for rt in (mav_rt, ros_rt):
                now = time.monotonic()
                decision = rt.step_supervisor(now, states[rt])
                states[rt].act(decision, now, rt.period)
        mav_sp = [m for m in sent["mavlink"] if m.get_type() == "SET_ATTITUDE_TARGET"]
        assert len(mav_sp) == len(sent["ros2"]) >= 290
        assert states[mav_rt].elapsed > 2.5  # the trajectory was flown, not held
        mav_q = np.float32([m.q for m in mav_sp])
        ros_q = np.float32([list(m.q_d) for m in sent["ros2"]])
        np.testing.assert_array_equal(mav_q, ros_q)
        np.testing.assert_array_equal(np.float32([m.thrust for m in mav_sp]),
                                      np.float32([-m.thrust_body[2] for m in sent["ros2"]]))
        assert np.ptp(mav_q[:, 1]) > 1e-3  # the commands did move
    finally:
        mav_rt.log.close()
        mav_rt.close_transport()
        ros_rt.log.close()
        ros_rt.close_transport()


def test_motion_capture_topics_are_read_in_ros_frames():
    """REP 103 (world ENU, body FLU) into the core's frame (x north, y west, z up): a vehicle
    at 2 m east, 1 m north, 3 m up, its nose to the north, flying forward at 1 m/s and yawing
    left at 0.5 rad/s."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    from slflc.vehicle import frames
    from slflc.vehicle.ros2 import messages

    odometry = Odometry()
    odometry.header.stamp.sec, odometry.header.stamp.nanosec = 12, 500_000_000
    p = odometry.pose.pose
    p.position.x, p.position.y, p.position.z = 2.0, 1.0, 3.0
    p.orientation.w = p.orientation.z = math.sqrt(0.5)  # body x along ENU's y: north
    odometry.twist.twist.linear.x = 1.0                  # forward
    odometry.twist.twist.angular.z = 0.5                 # yawing left (FLU z up)
    m = messages.decode_odometry(odometry)
    assert m.position == pytest.approx((1.0, -2.0, 3.0))
    assert m.velocity == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)
    roll, pitch, yaw = frames.euler_from_quaternion(m.quaternion)
    assert (roll, pitch, yaw) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)  # NED yaw 0: north
    assert m.rates == pytest.approx((0.0, 0.0, -0.5))   # FRD: a left yaw is negative r
    assert m.stamp == 12.5
    pose = PoseStamped()
    pose.pose = p
    pose.header = odometry.header
    q = messages.decode_pose(pose)
    assert q.position == m.position and q.quaternion == m.quaternion and q.velocity is None
    # facing east (ENU identity) is NED yaw +90 deg, the core's -90 deg
    pose.pose.orientation.w, pose.pose.orientation.z = 1.0, 0.0
    _, _, yaw_ned = frames.euler_from_quaternion(messages.decode_pose(pose).quaternion)
    assert yaw_ned == pytest.approx(math.pi / 2)
