"""The ``slflc`` command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

SECTIONS = ("second-order", "cases", "statistics")


class ConfigurationError(click.ClickException):
    """A one-line error about the user's configuration; exits with code 2."""

    exit_code = 2

    def show(self, file=None) -> None:
        click.echo(f"error: {self.message}", err=True)


class UnexpectedError(click.ClickException):
    """A bug, not the user's input: shown as such in one line (SLFLC_DEBUG=1 shows the
    traceback); exits with code 1."""

    exit_code = 1

    def show(self, file=None) -> None:
        click.echo(f"internal error: {self.message} (please report it; SLFLC_DEBUG=1 shows "
                   "where)", err=True)


class FiniteFloat(click.FloatRange):
    """A float option in a range that also refuses NaN and infinities."""

    def convert(self, value, param, ctx):
        import math

        number = super().convert(value, param, ctx)
        if number is not None and not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


def fail_on_value_error(fn):
    """Bad input (InputError, an unreadable or unwritable path) becomes one line and exit code 2;
    anything else is reported as an internal error, never as a configuration error."""
    import functools
    import os

    from slflc.errors import InputError

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (click.ClickException, click.exceptions.Exit, click.Abort, SystemExit):
            raise
        except InputError as exc:
            raise ConfigurationError(_one_line(exc)) from None
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            raise ConfigurationError(f"{where}{exc.strerror or _one_line(exc)}") from None
        except Exception as exc:
            if os.environ.get("SLFLC_DEBUG"):
                raise
            raise UnexpectedError(f"{type(exc).__name__}: {_one_line(exc)}") from None

    return wrapper


def writable_dir(ctx, param, value: Path) -> Path:
    """An output folder that exists or can be made, and can be written to."""
    import os

    try:
        value.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigurationError(f"{param.opts[0]}: cannot create {value} "
                                 f"({exc.strerror or exc})") from None
    if not os.access(value, os.W_OK | os.X_OK):
        raise ConfigurationError(f"{param.opts[0]}: {value} is not writable")
    return value


def writable_file(ctx, param, value: Path) -> Path:
    """An output file whose folder exists or can be made, and that can be written to."""
    try:
        value.parent.mkdir(parents=True, exist_ok=True)
        with open(value, "a"):
            pass
    except OSError as exc:
        raise ConfigurationError(f"{param.opts[0]}: cannot write {value} "
                                 f"({exc.strerror or exc})") from None
    return value


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="slflc")
def main() -> None:
    """SL-FLC: simple-learning feedback-linearisation control for aerial robots."""


@main.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results"), show_default=True, callback=writable_dir,
              help="Folder for figures, data, summary.")
@click.option("--only", type=click.Choice(SECTIONS), multiple=True,
              help="Run only these studies (repeatable). Default: all.")
@click.option("--workers", type=click.IntRange(min=1, max=256), default=None,
              help="Processes to use (default: all cores).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def reproduce(out_dir: Path, only: tuple[str, ...], workers: int | None, progress: bool) -> None:
    """Reproduce the paper's studies: Section IV, Cases I-III and their statistics.

    Writes DIR/report.html (self-contained), DIR/report.md, DIR/summary.json, the figures under
    DIR/figures/ and every time series under DIR/data/ (Parquet).
    """
    from slflc import runs
    from slflc.studies import reproduce as study
    from slflc.studies import second_order

    summary = study.reproduce(out_dir, only or SECTIONS, workers=workers, progress=progress)
    if "second_order" in summary:
        click.echo("Section IV, second-order example (Fig. 2):")
        click.echo(second_order.format_table(summary["second_order"]))
    for case in ("case_I", "case_II", "case_III"):
        if case in summary:
            click.echo(f"\n{case}:")
            click.echo(runs.format_table(summary[case]))
    click.echo(f"\nfinished in {summary['elapsed_s']:.1f} s; wrote {out_dir / 'report.html'}, "
               f"{out_dir / 'report.md'}, {out_dir / 'summary.json'}")


@main.command()
@click.argument("scenario_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--controller", "laws", multiple=True,
              type=click.Choice(["flc", "flc_i", "sl_flc", "dob_flc"]),
              help="Laws to fly (repeatable). Default: the scenario's list.")
@click.option("--trajectory", type=click.Choice(["hover", "figure_eight", "circle_ground", "vertical_sine"]),
              help="Override the scenario's trajectory kind.")
@click.option("--time", "duration", type=FiniteFloat(min=0.01, max=36000), help="Flight time (s).")
@click.option("--seed", type=click.IntRange(min=0), help="Seed of noise and turbulence.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("flight"), show_default=True, callback=writable_dir)
@fail_on_value_error
def simulate(scenario_file, laws, trajectory, duration, seed, out_dir) -> None:
    """Fly the simulated tricopter through a scenario (TOML) or the default 8-shape.

    Writes DIR/flight.parquet (every signal of every law), DIR/figures/*.png (the paper's panel
    set) and DIR/summary.json (mean Euclidean and |z| errors).
    """
    from slflc import runs
    from slflc.scenario import Scenario, load_scenario, parse_scenario

    scenario = load_scenario(scenario_file) if scenario_file else Scenario()
    overrides = scenario.model_dump()
    if trajectory:
        overrides["trajectory"]["kind"] = trajectory
    if duration:
        overrides["duration"] = duration
    if seed is not None:
        overrides["seed"] = seed
    scenario = parse_scenario(overrides, str(scenario_file or "scenario"))
    summary = runs.simulate_to(scenario, out_dir, laws or None)
    click.echo(f"{scenario.name}: {scenario.trajectory.kind}, {scenario.duration:g} s")
    click.echo(runs.format_table(summary["controllers"]))
    click.echo(f"wrote {out_dir}/flight.parquet, {out_dir}/figures/, {out_dir}/summary.json")


def _scenario_or_default(path):
    from slflc.scenario import Scenario, load_scenario

    return load_scenario(path) if path else Scenario()


@main.command()
@click.argument("scenario_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--connection", default="udpin:0.0.0.0:14540", show_default=True,
              help="udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE[:BAUD].")
@click.option("--controller", "law", default="sl_flc", show_default=True,
              type=click.Choice(["flc", "flc_i", "sl_flc", "dob_flc"]))
@click.option("--log", "log_path", default="flight.csv", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), callback=writable_file)
@click.option("--clock", type=click.Choice(["wall", "vehicle"]), default="wall", show_default=True,
              help="'vehicle': one cycle per estimate (lockstep with `slflc sitl --lockstep`).")
@click.option("--duration", type=FiniteFloat(min=0.1), help="Seconds of trajectory (default: the scenario's).")
@click.option("--target-system", default=1, show_default=True, type=click.IntRange(1, 255))
@click.option("--hover-thrust", type=FiniteFloat(0.05, 0.95), help="Overrides [flight] hover_thrust.")
@click.option("--mocap", "mocap_connection", default=None,
              help="A motion-capture stream (ODOMETRY, ATT_POS_MOCAP or VISION_POSITION_ESTIMATE) "
                   "on its own link, e.g. udpin:0.0.0.0:14550; it replaces the autopilot's estimate.")
@click.option("--signing-key", "signing_key", type=click.Path(dir_okay=False, path_type=Path),
              help="Sign MAVLink 2 frames with this key (32 bytes or 64 hex digits) and accept only "
                   "frames signed with it.")
@fail_on_value_error
def fly(scenario_file, connection, law, log_path, clock, duration, target_system, hover_thrust,
        mocap_connection, signing_key) -> None:
    """Fly a real (or MAVLink-simulated) vehicle: attitude and thrust set-points at 100 Hz.

    The trajectory and controller come from SCENARIO_FILE (default: the 8-shape). See the README
    section "Flying a real vehicle" before using it on hardware.
    """
    from slflc.mavlink.link import read_signing_key
    from slflc.mavlink.runtime import OffboardRuntime, RuntimeOptions
    from slflc.scenario import parse_scenario

    scenario = _scenario_or_default(scenario_file)
    if hover_thrust is not None:
        data = scenario.model_dump()
        data["flight"]["hover_thrust"] = hover_thrust
        scenario = parse_scenario(data)
    result = OffboardRuntime(scenario, RuntimeOptions(
        connection=connection, law=law, log_path=str(log_path), clock=clock, duration=duration,
        target_system=target_system, mocap_connection=mocap_connection,
        signing_key=read_signing_key(signing_key) if signing_key else None)).run()
    sys.exit(result.exit_code)


@main.command()
@click.argument("scenario_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--connection", default="udpout:127.0.0.1:14540", show_default=True)
@click.option("--autopilot", type=click.Choice(["px4", "ardupilot"]), default="px4", show_default=True)
@click.option("--lockstep", is_flag=True, help="Advance one estimate period per received set-point.")
@click.option("--speed", type=FiniteFloat(0.01, 100), default=1.0, show_default=True,
              help="Simulated seconds per wall second (without --lockstep).")
@click.option("--duration", type=FiniteFloat(min=0.1), help="Stop after this much simulated time.")
@click.option("--guid-options", type=click.IntRange(0, 255), default=8, show_default=True,
              help="ArduPilot GUID_OPTIONS the simulator reports.")
@click.option("--mocap", "mocap_connection", default=None,
              help="Also stream ATT_POS_MOCAP to this link (udpout:HOST:PORT), as a mocap bridge.")
@click.option("--on-ground", is_flag=True, help="Start standing on the ground, disarmed.")
@click.option("--hover-thrust", type=FiniteFloat(0.1, 0.8),
              help="Initial MPC_THR_HOVER / MOT_THST_HOVER (default: the scenario's [flight] hover_thrust).")
@click.option("--system-id", default=1, show_default=True, type=click.IntRange(1, 255))
@click.option("--signing-key", "signing_key", type=click.Path(dir_okay=False, path_type=Path),
              help="Sign MAVLink 2 frames with this key and accept only frames signed with it.")
@fail_on_value_error
def sitl(scenario_file, connection, autopilot, lockstep, speed, duration, guid_options,
         mocap_connection, on_ground, hover_thrust, system_id, signing_key) -> None:
    """Run the simulated tricopter as a MAVLink autopilot (PX4 or ArduPilot flavour).

    It hovers at the scenario's start in position mode (or stands on the ground with
    --on-ground), with the scenario's disturbances, and behaves towards MAVLink clients as the
    autopilot would: telemetry, parameters, modes, arming, takeoff and landing, and offboard
    set-points (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED) in OFFBOARD (PX4) or
    GUIDED / GUIDED_NOGPS (ArduPilot). Exits 1 if the vehicle crashes.
    """
    from slflc.mavlink.link import read_signing_key
    from slflc.mavlink.sitl import SimulatedAutopilot, SitlOptions

    scenario = _scenario_or_default(scenario_file)
    sim = SimulatedAutopilot(scenario, SitlOptions(
        connection=connection, autopilot=autopilot, lockstep=lockstep, speed=speed,
        duration=duration, guid_options=guid_options, mocap_connection=mocap_connection,
        on_ground=on_ground, hover_thrust=hover_thrust, system_id=system_id,
        signing_key=read_signing_key(signing_key) if signing_key else None))
    status, code = sim.run()
    for event in sim.events:
        click.echo(event)
    click.echo(status)
    sys.exit(code)


@main.command()
@click.argument("log_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("flight_report"), show_default=True, callback=writable_dir)
@fail_on_value_error
def report(log_file, out_dir) -> None:
    """Panels and summary numbers of a flight log written by `slflc fly`."""
    from slflc import flight, plots
    from slflc.mavlink import flight_log

    frame = flight_log.read_log(log_file)
    response = flight_log.response_from_log(frame, "flight")
    plots.flight_panels({"flight": response}, out_dir / "figures", title=str(log_file))
    summary = {"log": str(log_file), "metrics": flight.metrics(response),
               "timing": flight_log.timing_summary(frame),
               "rejected": int(frame["rejected"].max())}
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    m = summary["metrics"]
    click.echo(f"{log_file}: {summary['timing'].get('cycles', 0)} controlled cycles, mean Euclidean "
               f"error {m['mean_euclidean_error_m']:.4f} m, mean |z| {m['mean_abs_z_error_m']:.4f} m")
    timing = summary["timing"]
    if timing:
        click.echo(f"loop: mean period {timing['mean_period_s'] * 1000:.2f} ms, jitter std "
                   f"{timing['jitter_std_s'] * 1000:.2f} ms, overruns {timing['overruns']}, "
                   f"skipped {timing['skipped']}, held {timing['held']}, max compute "
                   f"{timing['max_compute_time_s'] * 1000:.2f} ms, max commanded tilt "
                   f"{timing['max_tilt_cmd_deg']:.1f} deg")
    click.echo(f"wrote {out_dir}/figures/, {out_dir}/summary.json")


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Fewer repetitions (for smoke tests).")
def bench(as_json: bool, quick: bool) -> None:
    """Measure the speed of the core, the binding and the studies."""
    from slflc import bench as benchmarks

    figures = benchmarks.run(quick=quick)
    if as_json:
        click.echo(json.dumps(figures))
    else:
        for key, value in figures.items():
            click.echo(f"{key:>24}: {value:.4g}" if isinstance(value, float) else f"{key:>24}: {value}")


if __name__ == "__main__":
    sys.exit(main())
