"""``slflc ros2``: the commands on PX4's ROS 2 topics (``pip install "slflc[ros2]"``, then
``scripts/build-px4-msgs``; docs/ros2.md). ``slflc sitl --ros2`` is the simulated vehicle on them."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from slflc.cli.errors import ConfigurationError, fail_on_value_error
from slflc.cli.options import (fly_law_option, duration_option, hover_thrust_option, scenario_argument, scenario_from,
                               writable_dir, writable_file)
from slflc.scenario.overrides import fly_law, with_overrides


class _Named:
    """What a click callback reads of its parameter: the option's name."""

    def __init__(self, name: str):
        self.opts = [name]


def check_ros_names(namespace: str, mocap_topic: str | None) -> None:
    """--namespace and --mocap-topic as ROS 2 names (rclpy's rules), each refused in one line."""
    from slflc.integrations.ros2 import environment

    for option, value, kind in (("--namespace", namespace, "namespace"),
                                ("--mocap-topic", mocap_topic, "topic")):
        why = environment.invalid_name(value, kind) if value else None
        if why is not None:
            raise ConfigurationError(f"{option}: {value!r} is no ROS 2 {kind} name ({why})")


@click.group()
def ros2() -> None:
    """SL-FLC on PX4's ROS 2 (uXRCE-DDS) topics."""


@ros2.command()
@scenario_argument
@fly_law_option
@click.option("--log", "log_path", default="flight.csv", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), callback=writable_file,
              help="The flight log (CSV) to write, as `slflc fly` writes it.")
@click.option("--bag", "bag_dir", default=None, type=click.Path(path_type=Path),
              help="Also record the flight's topics and its log as a ROS 2 bag (MCAP) in this new folder.")
@click.option("--clock", type=click.Choice(["wall", "vehicle"]), default="wall", show_default=True,
              help="'vehicle': one cycle per estimate.")
@duration_option("Seconds of trajectory (default: the scenario's).")
@click.option("--namespace", default="", help="PX4's UXRCE_DDS_NS (topics /NS/fmu/...).")
@click.option("--target-system", default=1, show_default=True, type=click.IntRange(1, 255),
              help="vehicle_command's target_system (PX4's MAV_SYS_ID).")
@hover_thrust_option("Overrides [flight] hover_thrust.")
@click.option("--mocap-topic", default=None,
              help="A motion-capture topic (REP 103: ENU world, FLU body) instead of vehicle_odometry.")
@click.option("--mocap-type", type=click.Choice(["pose", "odometry"]), default="pose", show_default=True,
              help="geometry_msgs/PoseStamped or nav_msgs/Odometry.")
@click.option("--priority", type=click.Choice(["normal", "high", "realtime"]), default="high",
              show_default=True, help="Scheduling priority of the control loop (as `slflc fly`).")
@fail_on_value_error
def fly(scenario_file, law, log_path, bag_dir, clock, duration, namespace, target_system,
        hover_thrust, mocap_topic, mocap_type, priority) -> None:
    """Fly PX4 over ROS 2: the supervisor, core, failsafes, log and exit codes of `slflc fly`,
    with attitude set-points on /fmu/in/vehicle_attitude_setpoint at the scenario's rate.

    Exits 0 when the trajectory was flown (or the flight was ended by a signal or the pilot), 1
    on a failsafe, 2 on bad input, a refusal to start, or without rclpy / px4_msgs.
    """
    from slflc.vehicle.ros2.node import Ros2OffboardRuntime, Ros2Options

    if bag_dir is not None and bag_dir.exists():
        raise ConfigurationError(f"--bag: {bag_dir} exists (a bag is written into a new folder)")
    if bag_dir is not None:
        writable_dir(None, _Named("--bag"), bag_dir.absolute().parent)
    if mocap_topic is not None and not mocap_topic.strip():
        raise ConfigurationError("--mocap-topic: an empty name (give the motion-capture topic)")
    if mocap_topic is None and mocap_type != "pose":
        raise ConfigurationError("--mocap-type: needs --mocap-topic (the estimate is vehicle_odometry "
                                 "without it)")
    check_ros_names(namespace, mocap_topic)
    source = str(scenario_file or "scenario")
    scenario = scenario_from(scenario_file)
    law = fly_law(scenario, law, source)
    scenario = with_overrides(scenario, source, hover_thrust=hover_thrust)
    try:
        runtime = Ros2OffboardRuntime(scenario, Ros2Options(
            law=law, log_path=str(log_path), clock=clock, duration=duration, namespace=namespace,
            target_system=target_system, mocap_topic=mocap_topic, mocap_type=mocap_type,
            bag=str(bag_dir) if bag_dir else None, priority=priority))
    except RuntimeError as exc:
        raise ConfigurationError(f"ros2: {exc}") from None
    sys.exit(runtime.run().exit_code)
