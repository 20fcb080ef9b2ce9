"""The commands of a vehicle, real or simulated: ``fly``, ``sitl``, ``report``, ``identify`` and
``replay``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from slflc.cli.errors import ConfigurationError, exit_for_flights, fail_on_value_error
from slflc.cli.options import (fly_law_option, FiniteFloat, airframe_option, connection_option, duration_option,
                               hover_thrust_option, out_option, scenario_argument, scenario_from,
                               seed_option, signing_key_option, writable_file)
from slflc.core.storage import write_text
from slflc.scenario.overrides import fly_law, with_overrides
from slflc.scenario.schema import LAWS


@click.command()
@scenario_argument
@connection_option("udpin:0.0.0.0:14540",
                   "The autopilot's link: udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE[:BAUD].")
@fly_law_option
@click.option("--log", "log_path", default="flight.csv", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), callback=writable_file,
              help="The flight log (CSV) to write.")
@click.option("--clock", type=click.Choice(["wall", "vehicle"]), default="wall", show_default=True,
              help="'vehicle': one cycle per estimate (lockstep with `slflc sitl --lockstep`).")
@duration_option("Seconds of trajectory (default: the scenario's).")
@click.option("--target-system", default=1, show_default=True, type=click.IntRange(1, 255),
              help="The autopilot's MAVLink system id (`slflc sitl --system-id`).")
@hover_thrust_option("Overrides [flight] hover_thrust.")
@click.option("--mocap", "mocap_connection", default=None,
              help="A motion-capture stream (ODOMETRY, ATT_POS_MOCAP or VISION_POSITION_ESTIMATE) "
                   "on its own link, e.g. udpin:0.0.0.0:14550; it replaces the autopilot's estimate.")
@click.option("--priority", type=click.Choice(["normal", "high", "realtime"]), default="high",
              show_default=True,
              help="Scheduling priority of the control loop: high is nice -10, realtime is "
                   "SCHED_FIFO (both need root or CAP_SYS_NICE; without, it says so and flies at "
                   "normal priority).")
@signing_key_option
@fail_on_value_error
def fly(scenario_file, connection, law, log_path, clock, duration, target_system, hover_thrust,
        mocap_connection, priority, signing_key) -> None:
    """Fly a real (or MAVLink-simulated) vehicle: attitude and thrust set-points at 100 Hz.

    The trajectory comes from SCENARIO_FILE (default: the 8-shape). It flies one law:
    --controller, else the scenario's `controllers` if it names exactly one, else SL-FLC if the
    scenario names none; a scenario that names several needs --controller (exit code 2). Exits 0
    when the trajectory was flown (or the flight was ended by a signal or the pilot), 1 on a
    failsafe, 2 on bad input or a refusal to start. See the README section "Flying a real
    vehicle" before using it on hardware.
    """
    from slflc.vehicle.link import parse_url, read_signing_key
    from slflc.vehicle.runtime import OffboardRuntime, RuntimeOptions

    for option, url in (("--connection", connection), ("--mocap", mocap_connection)):
        if url and url.startswith("udpin:") and parse_url(url)[2] == 0:
            raise ConfigurationError(f"{option}: port 0 in {url} listens on a port the system "
                                     "picks, which no autopilot sends to; give the port it sends "
                                     "to (e.g. udpin:0.0.0.0:14540)")
    source = str(scenario_file or "scenario")
    scenario = scenario_from(scenario_file)
    law = fly_law(scenario, law, source)
    scenario = with_overrides(scenario, source, hover_thrust=hover_thrust)
    result = OffboardRuntime(scenario, RuntimeOptions(
        connection=connection, law=law, log_path=str(log_path), clock=clock, duration=duration,
        target_system=target_system, mocap_connection=mocap_connection, priority=priority,
        signing_key=read_signing_key(signing_key) if signing_key else None)).run()
    sys.exit(result.exit_code)


@click.command()
@scenario_argument
@connection_option("udpout:127.0.0.1:14540",
                   "Where the MAVLink client is: udpout:HOST:PORT, udpin:HOST:PORT or "
                   "serial:DEVICE[:BAUD].")
@click.option("--autopilot", type=click.Choice(["px4", "ardupilot"]), default="px4", show_default=True)
@click.option("--lockstep", is_flag=True, help="Advance one estimate period per received set-point.")
@click.option("--speed", type=FiniteFloat(0.01, 100), default=1.0, show_default=True,
              help="Simulated seconds per wall second (without --lockstep).")
@duration_option("Stop after this much simulated time in s (default: run until stopped).")
@seed_option
@airframe_option
@click.option("--guid-options", type=click.IntRange(0, 255), default=8, show_default=True,
              help="ArduPilot GUID_OPTIONS the simulator reports.")
@click.option("--mocap", "mocap_connection", default=None,
              help="Also stream ATT_POS_MOCAP to this link (udpout:HOST:PORT), as a mocap bridge.")
@click.option("--on-ground", is_flag=True, help="Start standing on the ground, disarmed.")
@hover_thrust_option("Initial MPC_THR_HOVER / MOT_THST_HOVER, within that parameter's range "
                     "(default: the scenario's [flight] hover_thrust).")
@click.option("--system-id", default=1, show_default=True, type=click.IntRange(1, 255),
              help="The simulated autopilot's MAVLink system id (`slflc fly --target-system`).")
@signing_key_option
@click.option("--ros2", "ros2", is_flag=True,
              help="Serve PX4's ROS 2 topics (/fmu/out, /fmu/in) instead of MAVLink (slflc[ros2]).")
@click.option("--namespace", default="", help="With --ros2: PX4's UXRCE_DDS_NS (topics /NS/fmu/...).")
@click.option("--priority", type=click.Choice(["normal", "high", "realtime"]), default="normal",
              show_default=True,
              help="Scheduling priority (as `slflc fly`'s): the simulated vehicle stands for an "
                   "autopilot, a computer of its own; high keeps a busy host from starving it.")
@fail_on_value_error
def sitl(scenario_file, connection, autopilot, lockstep, speed, duration, seed, airframe,
         guid_options, mocap_connection, on_ground, hover_thrust, system_id, signing_key, ros2,
         namespace, priority) -> None:
    """Run the simulated vehicle as a MAVLink autopilot (PX4 or ArduPilot flavour), reporting
    its airframe's MAV_TYPE (tricopter 15, quadrotor 2, hexarotor 13).

    It hovers at the scenario's start in position mode (or stands on the ground with
    --on-ground), with the scenario's disturbances, and behaves towards MAVLink clients as the
    autopilot would: telemetry, parameters, modes, arming, takeoff and landing, and offboard
    set-points (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED) in OFFBOARD (PX4) or
    GUIDED / GUIDED_NOGPS (ArduPilot). Exits 0 at the end of --duration or on a signal, 1 if
    the vehicle crashes (a touchdown faster than 3.5 m/s included), 2 on bad input.
    """
    from slflc.vehicle.link import read_signing_key
    from slflc.vehicle.sitl import SimulatedAutopilot, SitlOptions

    scenario = with_overrides(scenario_from(scenario_file), str(scenario_file or "scenario"),
                              seed=seed, airframe=airframe)
    if ros2:
        from slflc.cli.ros2 import check_ros_names

        check_ros_names(namespace, None)
    if priority != "normal":
        from slflc.vehicle.offboard import raise_priority

        click.echo(f"running at {raise_priority(priority)}", err=True)
    if ros2:
        sim = ros2_vehicle(scenario, autopilot, lockstep, mocap_connection, signing_key,
                           speed=speed, duration=duration, on_ground=on_ground,
                           hover_thrust=hover_thrust, system_id=system_id, namespace=namespace)
    else:
        sim = SimulatedAutopilot(scenario, SitlOptions(
            connection=connection, autopilot=autopilot, lockstep=lockstep, speed=speed,
            duration=duration, guid_options=guid_options, mocap_connection=mocap_connection,
            on_ground=on_ground, hover_thrust=hover_thrust, system_id=system_id,
            signing_key=read_signing_key(signing_key) if signing_key else None))
    status, _ = sim.run()
    for event in sim.events:
        click.echo(event)
    click.echo(status)
    exit_for_flights({"vehicle": status})


def ros2_vehicle(scenario, autopilot, lockstep, mocap_connection, signing_key, **options):
    """`slflc sitl --ros2`: the simulated vehicle on PX4's ROS 2 topics."""
    from slflc.vehicle.ros2.sitl import Ros2SimulatedVehicle, Ros2SitlOptions

    for given, what in ((autopilot != "px4", "--autopilot ardupilot"), (lockstep, "--lockstep"),
                        (mocap_connection, "--mocap"), (signing_key, "--signing-key")):
        if given:
            raise ConfigurationError(f"--ros2: {what} is MAVLink's; PX4's ROS 2 topics have no such thing")
    try:
        return Ros2SimulatedVehicle(scenario, Ros2SitlOptions(**options))
    except RuntimeError as exc:
        raise ConfigurationError(f"--ros2: {exc}") from None


@click.command()
@click.argument("log_file", type=click.Path(exists=True, path_type=Path))
@out_option("flight_report", "Folder for the figures and summary.")
@fail_on_value_error
def report(log_file, out_dir) -> None:
    """Panels and summary numbers of a flight log written by `slflc fly`, or of the ROS 2 bag
    of `slflc ros2 fly --bag` (told by content)."""
    from slflc.sim import flight
    from slflc.report import plots
    from slflc.vehicle import flight_log

    frame = flight_log.read_log(log_file)
    response = flight_log.response_from_log(frame, "flight")
    plots.flight_panels({"flight": response}, out_dir / "figures", title=str(log_file))
    summary = {"log": str(log_file), "metrics": flight.metrics(response),
               "timing": flight_log.timing_summary(frame),
               "rejected": int(frame["rejected"].max())}
    out_dir.mkdir(parents=True, exist_ok=True)
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2))
    m = summary["metrics"]
    click.echo(f"{log_file}: {summary['timing'].get('cycles', 0)} controlled cycles, mean Euclidean "
               f"error {m['mean_euclidean_error_m']:.4f} m, mean |z| {m['mean_abs_z_error_m']:.4f} m")
    timing = summary["timing"]
    if timing:
        click.echo(f"loop: mean period {timing['mean_period_s'] * 1000:.2f} ms, jitter std "
                   f"{timing['jitter_std_s'] * 1000:.2f} ms, overruns {timing['overruns']}, "
                   f"skipped {timing['skipped']}, held {timing['held']}, caught up "
                   f"{timing['caught_up']}, max compute "
                   f"{timing['max_compute_time_s'] * 1000:.2f} ms, max commanded tilt "
                   f"{timing['max_tilt_cmd_deg']:.1f} deg")
    click.echo(f"wrote {out_dir}/figures/, {out_dir}/summary.json")


@click.command()
@click.argument("log_file", type=click.Path(exists=True, path_type=Path))
@click.option("--scenario", "scenario_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="The scenario the log flew (default: the 8-shape defaults).")
@click.option("--controller", "law", type=click.Choice(LAWS),
              help="The law an slflc log flew, recorded (default: as `slflc fly` chooses from the scenario).")
@click.option("--mass", type=FiniteFloat(0.3, 10.0),
              help="The vehicle's mass in kg, which no log holds (default: the scenario's; motion "
                   "and commands alone give thrust and drag per unit mass).")
@click.option("--holdout", type=FiniteFloat(0.05, 0.8), default=0.3, show_default=True,
              help="The last part of each flight (of its airborne time) held out of the fit and "
                   "predicted to validate it.")
@out_option("identified", "Folder for scenario.toml, vehicle.toml and identification.json.")
@fail_on_value_error
def identify(log_file, scenario_file, law, mass, holdout, out_dir) -> None:
    """Fit a model of the vehicle that flew a log: a PX4 ULog, an ArduPilot DataFlash .BIN, a
    `slflc fly` CSV or a ROS 2 bag (`slflc ros2 fly --bag`'s, or PX4's /fmu topics; told apart by
    content).

    Every log alike, read into one flight table: airborne segments, the attitude's total delay
    and lag per axis, hover thrust, battery loss, drag and wind, the estimate's noise, each with
    its bootstrap spread, validated on the held-out rest of each flight beside two baselines
    (`slflc replay` feeds a log's commands through the simulator). Writes DIR/scenario.toml (flies in `slflc simulate`
    and `slflc sitl`), DIR/vehicle.toml and DIR/identification.json.
    """
    from slflc.vehicle.logs import slflc_csv
    from slflc.vehicle.logs.read import log_format, read_flight

    scenario = scenario_from(scenario_file)
    if log_format(log_file) == "ros2bag" and bag_has_slflc_log(log_file):  # the node's own log, as its CSV
        table = slflc_csv.read(log_file)
    else:
        table = read_flight(log_file)
    flown = fly_law(scenario, law, str(scenario_file or "scenario")) if table.source == "slflc CSV" else None
    identify_flight(table, scenario, mass, holdout, out_dir, flown)


def bag_has_slflc_log(path) -> bool:
    from slflc.core.errors import InputError
    from slflc.vehicle import flight_log

    try:
        flight_log.bag_log_text(path)
    except InputError:
        return False
    return True


def identify_flight(table, scenario, mass, holdout, out_dir, flown_law=None) -> None:
    """identify on a flight table, whatever log it came from: the model fitted on the log's own
    samples and validated on its held-out rest (``flown_law``: the law an slflc log flew, recorded)."""
    from slflc.vehicle import log_identification

    result = log_identification.identify_log(table, holdout)
    if flown_law:
        result["flown_law"] = flown_law
    tables, warnings = log_identification.scenario_tables(result, scenario, mass)
    result["warnings"] = warnings + result["warnings"]  # the assumed mass in the report and JSON too
    path = log_identification.write(result, tables, scenario, out_dir)
    click.echo(table.describe())
    click.echo(f"airborne {result['airborne_s']:.0f} s in {len(result['segments'])} segment(s); "
               f"fitted on {result['training_s']:.0f} s, validated on {result['held_out_s']:.0f} s")
    for axis, a in result["attitude"].items():
        click.echo(f"{axis}: total lag {a['total_lag'] * 1000:.0f} +- {a['total_lag_std'] * 1000:.0f} ms "
                   f"(delay {a['delay'] * 1000:.0f} ms, lag {a['time_constant'] * 1000:.0f} ms), gain "
                   f"{a['gain']:.2f} +- {a['gain_std']:.2f}")
    td = result["thrust_drag_wind"]
    click.echo(f"hover thrust {td['hover_thrust']:.3f} +- {td['hover_thrust_std']:.3f}, battery "
               f"{td['thrust_loss_per_minute'] * 100:.1f} +- {td['thrust_loss_per_minute_std'] * 100:.1f} %/min, "
               f"drag {td['drag_per_mass']:.3f} +- {td['drag_per_mass_std']:.3f} /s, wind "
               f"({td['wind_x']:.1f}, {td['wind_y']:.1f}) m/s")
    v = result["validation"]
    for group in ("attitude", "velocity_change"):
        for axis, r in v[group].items():
            click.echo(f"held out {group} {axis}: VAF " + ", ".join(
                f"{name} {m['vaf']:.2f}" for name, m in r.items()))
    for warning in result["warnings"]:
        click.echo(f"warning: {warning}", err=True)
    for law, reason in result["refused_laws"].items():
        click.echo(f"warning: {law} left out of the identified scenario's controllers: {reason}",
                   err=True)
    click.echo(f"wrote {path}, {out_dir}/vehicle.toml, {out_dir}/identification.json, {out_dir}/report.html, "
               f"{out_dir}/figures/")


@click.command()
@click.argument("log_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--scenario", "scenario_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="The vehicle to replay through, e.g. identify's scenario.toml (default: the "
                   "8-shape defaults).")
@out_option("replayed", "Folder for replay.json and figures/replay.png.")
@fail_on_value_error
def replay(log_file, scenario_file, out_dir) -> None:
    """Feed a log's commands (any format identify reads) through the simulated vehicle in 4 s
    windows, each from the logged state, and plot logged against simulated attitude and
    velocity."""
    from slflc.vehicle import replay as replaying
    from slflc.vehicle.logs.read import read_flight

    result = replaying.replay(read_flight(log_file), scenario_from(scenario_file))
    paths = replaying.write(result, out_dir)
    click.echo(f"{result['windows']} windows, {len(result['failed'])} ended early"
               + (f" (the first at t = {result['failed'][0]['t']:.1f} s: {result['failed'][0]['why']})"
                  if result["failed"] else ""))
    click.echo("RMS simulated - logged: " + ", ".join(
        f"{n} {v:.3g}" for n, v in result["rms"].items() if v is not None) + " (rad, m/s)")
    click.echo("wrote " + ", ".join(str(p) for p in paths))
