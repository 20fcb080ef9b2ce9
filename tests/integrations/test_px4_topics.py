"""PX4's bridge topic names (PX4 v1.16+ message versioning: a message that declares
MESSAGE_VERSION = N > 0 is on TOPIC_vN; version 0, or an older px4_msgs without the constant, has
no suffix), without ROS."""

import types

from slflc.integrations.ros2 import environment, px4_topics


def test_a_versioned_message_gets_its_suffix_and_an_unversioned_one_none():
    assert px4_topics.topic("out", "vehicle_status", "", 4) == "/fmu/out/vehicle_status_v4"
    assert px4_topics.topic("in", "vehicle_command", "uav1", 0) == "/uav1/fmu/in/vehicle_command"
    px4 = types.SimpleNamespace(VehicleStatus=type("VehicleStatus", (), {"MESSAGE_VERSION": 4}),
                                VehicleOdometry=type("VehicleOdometry", (), {"MESSAGE_VERSION": 0}),
                                VehicleAttitudeSetpoint=type("VehicleAttitudeSetpoint", (), {}))
    assert environment.px4_topic(px4, "out", "vehicle_status") == "/fmu/out/vehicle_status_v4"
    assert environment.px4_topic(px4, "out", "vehicle_odometry") == "/fmu/out/vehicle_odometry"
    # an older px4_msgs (no MESSAGE_VERSION): PX4's names before versioning
    assert environment.px4_topic(px4, "in", "vehicle_attitude_setpoint", "/x/") == \
        "/x/fmu/in/vehicle_attitude_setpoint"


def test_a_bags_topics_are_read_with_or_without_the_version():
    assert px4_topics.unversioned("vehicle_status_v4") == "vehicle_status"
    assert px4_topics.unversioned("vehicle_odometry") == "vehicle_odometry"
    assert px4_topics.unversioned("battery_v_x") == "battery_v_x"


def test_names_that_are_no_ros_names_are_refused_in_one_line():
    pytest = __import__("pytest")
    pytest.importorskip("rclpy", reason="rclpy checks the names (pip install 'slflc[ros2]')")
    assert environment.invalid_name("uav1", "namespace") is None
    assert environment.invalid_name("/vrpn/body/pose", "topic") is None
    for value, kind in (("bad ns!", "namespace"), ("1abc", "namespace"), ("/a//b", "topic"),
                        ("not a topic", "topic")):
        why = environment.invalid_name(value, kind)
        assert why and "\n" not in why, (value, why)
