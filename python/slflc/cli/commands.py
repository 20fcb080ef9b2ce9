"""The ``slflc`` command line."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import click

from slflc import _core
from slflc.sim.status import BAD_INPUT, COMPLETED, FAILED, flight_exit_code

from slflc.paper.reproduce import SECTIONS
from slflc.scenario.overrides import FLY_DEFAULT_LAW, fly_law, with_overrides
from slflc.scenario.schema import LAWS
from slflc.core.storage import write_text


class ConfigurationError(click.ClickException):
    """A one-line error about the user's input; exits with code 2."""

    exit_code = BAD_INPUT

    def show(self, file=None) -> None:
        click.echo(f"error: {self.message}", err=True)


class FlightFailed(click.ClickException):
    """A flight that crashed, diverged or ended in a failsafe; exits with code 1."""

    exit_code = FAILED

    def show(self, file=None) -> None:
        click.echo(f"failed: {self.message}", err=True)


class UnexpectedError(click.ClickException):
    """A bug, not the user's input: shown as such in one line (SLFLC_DEBUG=1 shows the
    traceback); exits with code 1."""

    exit_code = FAILED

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


def _on_user_path(exc: OSError, user_paths) -> bool:
    """Whether ``exc`` is about one of the paths the user gave (or a file inside one)."""
    import os

    given = [os.path.abspath(p) for p in user_paths]
    for name in (exc.filename, exc.filename2):
        if name is None or isinstance(name, int):
            continue
        path = os.path.abspath(os.fsdecode(name))
        if any(path == g or path.startswith(g.rstrip(os.sep) + os.sep) for g in given):
            return True
    return False


def fail_on_value_error(fn):
    """Run a command so that no traceback reaches the user.

    Bad input (:class:`slflc.core.errors.InputError`, or an ``OSError`` about a path the user gave)
    becomes one line and exit code 2. Any other exception, a ``ValueError`` included, is a bug:
    one line saying "internal error" and exit code 1 (``SLFLC_DEBUG=1`` shows its traceback).

    Parameters
    ----------
    fn : callable
        The command's function; its ``pathlib.Path`` arguments are the user's paths.

    Returns
    -------
    callable
        ``fn`` wrapped.
    """
    import functools
    import os

    from slflc.core.errors import InputError

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (click.ClickException, click.exceptions.Exit, click.Abort, SystemExit):
            raise
        except InputError as exc:
            raise ConfigurationError(_one_line(exc)) from None
        except BrokenPipeError:  # the reader went away (`| head`): stop quietly
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            sys.exit(0)
        except Exception as exc:
            user_paths = [v for v in (*args, *kwargs.values()) if isinstance(v, Path)]
            if isinstance(exc, OSError) and _on_user_path(exc, user_paths):
                raise ConfigurationError(f"{exc.filename}: {exc.strerror or _one_line(exc)}") from None
            if os.environ.get("SLFLC_DEBUG"):
                raise
            raise UnexpectedError(f"{type(exc).__name__}: {_one_line(exc)}") from None

    return wrapper


def exit_for_flights(statuses: dict[str, str]) -> None:
    """End the command with the exit code of its flights: 1 if any failed, 2 if any was refused
    as bad input, else return (exit code 0).

    Parameters
    ----------
    statuses : dict of str to str
        Each flight's exit status by name (a law, say).

    Raises
    ------
    FlightFailed
        When a flight crashed, diverged or ended in a failsafe (exit code 1).
    ConfigurationError
        When a flight's configuration was refused (exit code 2).
    """
    codes = {name: flight_exit_code(status) for name, status in statuses.items()}
    worst = max(codes.values(), default=COMPLETED)
    if worst == COMPLETED:
        return
    message = "; ".join(f"{name}: {statuses[name]}" for name, code in codes.items() if code == worst)
    raise (FlightFailed if worst == FAILED else ConfigurationError)(message)


# ---- options shared by several commands: one name, one meaning ------------------------------

def scenario_argument(fn):
    return click.argument("scenario_file", required=False,
                          type=click.Path(dir_okay=False, path_type=Path))(fn)


def out_option(default: str, help: str):
    return click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
                        default=Path(default), show_default=True, callback=writable_dir, help=help)


def duration_option(help: str):
    """``--duration`` (s), with the scenario's range on every command."""
    return click.option("--duration", type=FiniteFloat(min=0.01, max=36000), help=help)


def airframe_option(fn):
    return click.option("--airframe", type=click.Choice(tuple(_core.airframes)),
                        help="The simulated vehicle's airframe preset (default: the scenario's "
                             "[vehicle] airframe, the tricopter unless it says otherwise).")(fn)


def seed_option(fn):
    return click.option("--seed", type=click.IntRange(min=0, max=2**63 - 1),
                        help="Seed of noise and turbulence (default: the scenario's).")(fn)


def connection_option(default: str, help: str):
    return click.option("--connection", default=default, show_default=True, help=help)


def signing_key_option(fn):
    return click.option("--signing-key", "signing_key",
                        type=click.Path(dir_okay=False, path_type=Path),
                        help="Sign MAVLink 2 frames with this key (32 bytes or 64 hex digits) and "
                             "accept only frames signed with it.")(fn)


def hover_thrust_option(help: str):
    """--hover-thrust, in the range [flight] hover_thrust declares (the scenario's schema)."""
    from slflc.scenario.schema import FlightRuntime

    bounds = {type(m).__name__: m for m in FlightRuntime.model_fields["hover_thrust"].metadata}
    low, high = bounds["Gt"].gt, bounds["Lt"].lt
    return click.option("--hover-thrust", type=FiniteFloat(low, high, min_open=True, max_open=True),
                        help=help)


def deprecated_time(ctx, param, value):
    """``simulate --time``: the old name of ``--duration``, hidden; it warns and still works."""
    if value is not None:
        click.echo("warning: --time is deprecated; use --duration", err=True)
    return value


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


class OneLineErrors(click.Group):
    """click's usage errors (a bad option value, an unknown option or command) as one line,
    ``error: ...``, with exit code 2, like every other bad input."""

    def main(self, *args, **kwargs):
        kwargs["standalone_mode"] = False
        try:
            code = super().main(*args, **kwargs)
        except click.UsageError as exc:
            hint = f" (see {exc.ctx.command_path} --help)" if exc.ctx is not None else ""
            click.echo(f"error: {_one_line(exc.format_message())}{hint}", err=True)
            sys.exit(BAD_INPUT)
        except click.ClickException as exc:  # ours (bad input, a failed flight): their own line
            exc.show()
            sys.exit(exc.exit_code)
        except click.exceptions.Abort:
            click.echo("error: aborted", err=True)
            sys.exit(FAILED)
        sys.exit(code if isinstance(code, int) else 0)


@click.group(cls=OneLineErrors, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="slflc")
def main() -> None:
    """SL-FLC: simple-learning feedback-linearisation control for aerial robots."""


@main.command()
@out_option("results", "Folder for figures, data, summary.")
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
    from slflc.report import runs
    from slflc.paper import reproduce as study
    from slflc.paper import second_order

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


def scenario_from(path: Path | None):
    """The scenario of the file ``path``, or the default one (the 8-shape) for None.

    Parameters
    ----------
    path : pathlib.Path or None
        A scenario file (TOML).

    Returns
    -------
    slflc.scenario.schema.Scenario
        The validated scenario (a bad file is an InputError naming it).
    """
    from slflc.scenario.schema import Scenario
    from slflc.scenario.files import load_scenario

    return load_scenario(path) if path else Scenario()


@main.command()
@scenario_argument
@click.option("--controller", "laws", multiple=True, type=click.Choice(LAWS),
              help="Laws to fly (repeatable). Default: the scenario's controllers.")
@click.option("--trajectory", type=click.Choice(["hover", "figure_eight", "circle_ground", "vertical_sine"]),
              help="Override the scenario's trajectory kind.")
@airframe_option
@duration_option("Flight time in s (default: the scenario's).")
@click.option("--time", "old_duration", type=FiniteFloat(min=0.01, max=36000), hidden=True,
              callback=deprecated_time, help="Deprecated name of --duration.")
@seed_option
@out_option("flight", "Folder for the flight data, figures and summary.")
@fail_on_value_error
def simulate(scenario_file, laws, trajectory, airframe, duration, old_duration, seed, out_dir) -> None:
    """Fly the simulated vehicle (default: the tricopter) through a scenario (TOML) or the
    default 8-shape.

    Flies each law of the scenario's controllers (or of --controller), with the same seed.
    Writes DIR/flight.parquet (every signal of every law), DIR/figures/*.png (the paper's panel
    set) and DIR/summary.json (mean Euclidean and |z| errors). Exits 1 if a flight crashed or
    diverged.
    """
    from slflc.report import runs

    scenario = with_overrides(scenario_from(scenario_file), str(scenario_file or "scenario"),
                              trajectory=trajectory, airframe=airframe, seed=seed,
                              duration=duration if duration is not None else old_duration)
    summary = runs.simulate_to(scenario, out_dir, laws or None)
    click.echo(f"{scenario.name}: {scenario.vehicle.airframe}, {scenario.trajectory.kind}, "
               f"{scenario.duration:g} s")
    click.echo(runs.format_table(summary["controllers"]))
    click.echo(f"wrote {out_dir}/flight.parquet, {out_dir}/figures/, {out_dir}/summary.json")
    exit_for_flights({law: m["exit_status"] for law, m in summary["controllers"].items()
                      if law != "improvement_pct"})


@main.command()
@scenario_argument
@connection_option("udpin:0.0.0.0:14540",
                   "The autopilot's link: udpin:HOST:PORT, udpout:HOST:PORT or serial:DEVICE[:BAUD].")
@click.option("--controller", "law", type=click.Choice(LAWS),
              help="The law to fly. Default: the scenario's controllers if they name one, else "
                   f"{FLY_DEFAULT_LAW} when the scenario names none.")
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


@main.command()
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
@fail_on_value_error
def sitl(scenario_file, connection, autopilot, lockstep, speed, duration, seed, airframe,
         guid_options, mocap_connection, on_ground, hover_thrust, system_id, signing_key) -> None:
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


@main.command()
@click.argument("log_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@out_option("flight_report", "Folder for the figures and summary.")
@fail_on_value_error
def report(log_file, out_dir) -> None:
    """Panels and summary numbers of a flight log written by `slflc fly`."""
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


@main.command()
@scenario_argument
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--flights/--no-flights", default=True, show_default=True,
              help="Also fly the scenario to find where it loses the trajectory as alpha_d grows "
                   "(the flown onset, beside the predicted boundary).")
@fail_on_value_error
def analyze(scenario_file, as_json: bool, flights: bool) -> None:
    """SL-FLC's stability per axis: eq. 30, the equivalent PID, the sampled loop's poles with the
    vehicle's response identified on the simulated vehicle, the alpha_d at which that loop loses
    stability, and (with --flights) the alpha_d from which the flown scenario loses the
    trajectory, per axis and on every axis at once.

    The scenario is analysed even when it would not fly (which `simulate` refuses).
    """
    import warnings

    from slflc.core.errors import InputError
    from slflc.experiments import onset
    from slflc.scenario import stability
    from slflc.scenario.schema import Scenario
    from slflc.scenario.files import load_scenario

    scenario = (load_scenario(scenario_file, sampled_check=False, law_checks=False)
                if scenario_file else Scenario())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control's notes on its numerical method
        result = stability.analyze(scenario)
    predicted = [a.predicted_alpha_d for a in result.values() if a.predicted_alpha_d is not None]
    every_axis = {"predicted_alpha_d": min(predicted) if predicted else None}
    flown, not_flown = None, None
    if flights:
        try:
            flown = {axis: onset.flown_onset(scenario, i, start=a.predicted_alpha_d)
                     for i, (axis, a) in enumerate(result.items())}
            every_axis["flown_onset_alpha_d"] = onset.flown_onset(
                scenario, None, start=every_axis["predicted_alpha_d"])
        except InputError as exc:  # what the core refuses to fly even with allow_unstable
            flown, not_flown = None, str(exc)
            every_axis["flown_onset_alpha_d"] = None
            every_axis["not_flown"] = not_flown
    if as_json:
        out = {axis: {**a.as_dict(), **({"flown_onset_alpha_d": flown[axis]} if flown else {})}
               for axis, a in result.items()}
        click.echo(json.dumps({**out, "every_axis": every_axis}))
    else:
        click.echo(stability.format_analysis(result, flown))
        line = f"alpha_d on every axis: predicted boundary {_alpha(every_axis['predicted_alpha_d'])}"
        if not_flown:
            line += f"; not flown: {not_flown}"
        elif flights:
            line += f", flown onset {_alpha(every_axis['flown_onset_alpha_d'])}"
        click.echo(line)


def _alpha(value) -> str:
    return "none below 50" if value is None else f"{value:.3f}"


def scheduler_options(fn):
    """``--scheduler ADDRESS``, ``--workers N`` and ``--serial``: where the flights run."""
    fn = click.option("--serial", is_flag=True,
                      help="Fly in this process, without Dask (for debugging).")(fn)
    fn = click.option("--workers", type=click.IntRange(min=1, max=1024), default=None,
                      help="Processes of the embedded LocalCluster (default: all cores).")(fn)
    return click.option("--scheduler", default=None, metavar="ADDRESS",
                        help="An existing Dask scheduler, e.g. tcp://HOST:8786 (default: an "
                             "embedded LocalCluster on all cores).")(fn)


def engine_target(scheduler: str | None, serial: bool) -> str | None:
    from slflc.core.errors import InputError

    if serial and scheduler:
        raise InputError("--serial: cannot be combined with --scheduler")
    return "serial" if serial else scheduler


@main.command()
@click.argument("campaign_file", type=click.Path(dir_okay=False, path_type=Path))
@out_option("campaign", "Folder for the Parquet dataset (DIR/flights/), the report and figures.")
@scheduler_options
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def campaign(campaign_file, out_dir, scheduler, workers, serial, progress) -> None:
    """Fly a campaign (TOML): factors over any scenario key, a grid, random or Latin hypercube
    design, every flight on Dask. CAMPAIGN_FILE is a file, or the name of one shipped in
    slflc/campaigns/ (wind_map.toml, stats_mass_drop.toml, stats_wind.toml).

    Rows stream into DIR/flights/controller=LAW/part-*.parquet, one a flight: its factors,
    metrics and exit status. A rerun skips the flights already in DIR (each is identified by a
    hash of its full scenario and law). Writes DIR/report.html with a heat map of the mean error
    per controller over two factors and each law's improvement over FLC. Exits 1 if a flight
    failed, 2 if one was refused (and none failed), after writing everything.
    """
    from slflc.experiments import campaign as campaigns
    from slflc.report.campaign_report import write_campaign_report

    spec = (campaigns.packaged_campaign(campaign_file.name)
            if not campaign_file.exists() and campaigns.is_packaged(str(campaign_file))
            else campaigns.load_campaign(campaign_file))
    result = campaigns.run_campaign(spec, out_dir, engine_target(scheduler, serial), workers,
                                    progress=progress)
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    rows = campaigns.campaign_rows(spec, result.rows, result.hashes)
    page = write_campaign_report(spec, rows, out_dir, result)
    click.echo(f"{spec.name}: {result.flights} flights, {result.flown} flown on {result.engine}, "
               f"{result.skipped} already done, in {result.elapsed_s:.1f} s; of all "
               f"{len(rows)}, {int((rows['exit_code'] == FAILED).sum())} failed, "
               f"{int((rows['exit_code'] == BAD_INPUT).sum())} refused")
    click.echo(f"wrote {out_dir / campaigns.FLIGHTS_DIR}/, {page}")
    codes = rows["exit_code"].astype(int)
    # a failure outweighs a refusal: refused points (an unstable SL-FLC) are part of many maps
    worst = FAILED if (codes == FAILED).any() else BAD_INPUT if (codes == BAD_INPUT).any() else COMPLETED
    if worst != COMPLETED:
        bad = rows[codes == worst]
        first = bad.iloc[0]
        message = (f"{len(bad)} of {len(rows)} flights {'failed' if worst == FAILED else 'refused'} "
                   f"(the first: {first.controller} #{int(first['index'])}: {first.exit_status}); "
                   f"see {page}")
        raise (FlightFailed if worst == FAILED else ConfigurationError)(message)


@main.command()
@click.argument("scenario_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--trials", type=click.IntRange(min=1, max=1_000_000), required=True,
              help="Finished trials the study should hold (a rerun resumes up to this many).")
@out_option("tune", "Folder for the study (study.db), best.toml, trials.csv, tune.json, figures.")
@click.option("--storage", default=None, metavar="URL",
              help="An Optuna RDB URL shared by several `slflc tune` processes, e.g. "
                   "postgresql+psycopg://USER@HOST/DB (default: sqlite:///DIR/study.db).")
@scheduler_options
@click.option("--seeds", type=click.IntRange(min=1, max=1000), default=3, show_default=True,
              help="Flights per trial: the scenario at this many seeds from its own.")
@click.option("--campaign", "campaign_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Fly this campaign's design points per trial instead of --seeds.")
@duration_option("Seconds per flight (default: the scenario's or the campaign's).")
@click.option("--gains", is_flag=True, help="Also tune k1_des and k2_des per axis (x0.5 to x2).")
@click.option("--second", type=click.Choice(sorted(["tilt", "effort"])), default=None,
              help="A second objective: the peak commanded tilt or the RMS virtual control.")
@click.option("--sampler-seed", type=click.IntRange(min=0, max=2**32 - 1), default=0,
              show_default=True, help="Seed of Optuna's TPE sampler.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def tune(scenario_file, trials, out_dir, storage, scheduler, workers, serial, seeds,
         campaign_file, duration, gains, second, sampler_seed, progress) -> None:
    """Tune SL-FLC's learning rates (and with --gains its gains) per axis with Optuna.

    The objective is the mean Euclidean error over a small campaign (the scenario at --seeds
    seeds, or --campaign's flights). Trials that the sampled-loop stability check refuses are
    pruned before flying. The first trial is the scenario's own parameters. Writes DIR/best.toml
    (a scenario `slflc simulate` flies), DIR/tune.json, DIR/trials.csv and DIR/figures/.
    """
    from slflc.experiments import campaign as campaigns
    from slflc.experiments import tune as tuning
    from slflc.scenario.files import load_scenario

    scenario = load_scenario(scenario_file)
    spec = campaigns.load_campaign(campaign_file) if campaign_file else None
    setup = tuning.make_setup(scenario, seeds, duration, spec, gains, second)
    with campaigns.Engine(engine_target(scheduler, serial), workers) as engine:
        study = tuning.run_tune(setup, out_dir, trials, storage, engine, sampler_seed, progress)
    summary = json.loads((out_dir / "tune.json").read_text())
    names = summary["objectives"]
    if summary["paper"] and summary["paper"]["values"]:
        click.echo(f"scenario's parameters (trial {summary['paper']['trial']}): "
                   + ", ".join(f"{n} {v:.5f}" for n, v in zip(names, summary["paper"]["values"])))
    best = summary["best"]
    click.echo(f"best (trial {best['trial']} of {summary['trials']}; {summary['refused']} refused, "
               f"{summary['failed']} failed): "
               + ", ".join(f"{n} {v:.5f}" for n, v in zip(names, best["values"])))
    for key in tuning.RATE_RANGES:
        click.echo(f"  controller.{key} = [" + ", ".join(
            f"{best['params'][f'{key}[{i}]']:.4g}" for i in range(3)) + "]")
    if gains:
        click.echo("  gain scales (x, y, z) = " + ", ".join(
            f"{best['params'][f'gain_scale_{a}']:.3f}" for a in tuning.AXES))
    click.echo(f"study {study.study_name} in {storage or f'sqlite:///{out_dir}/study.db'}; wrote "
               f"{out_dir / 'best.toml'}, {out_dir / 'tune.json'}, {out_dir / 'figures'}/")


@main.command()
@click.argument("log_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--scenario", "scenario_file", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="The scenario the log flew (default: the 8-shape defaults).")
@click.option("--controller", "law", type=click.Choice(LAWS),
              help="The law the log flew (default: as `slflc fly` chooses from the scenario).")
@click.option("--mass", type=FiniteFloat(0.3, 10.0),
              help="The vehicle's mass in kg, which no log holds (default: the scenario's; motion "
                   "and commands alone give thrust and drag per unit mass).")
@click.option("--holdout", type=FiniteFloat(0.05, 0.8), default=0.3, show_default=True,
              help="The last part of each flight (of its airborne time) held out of the fit and "
                   "predicted to validate it.")
@out_option("identified", "Folder for scenario.toml, vehicle.toml and identification.json.")
@fail_on_value_error
def identify(log_file, scenario_file, law, mass, holdout, out_dir) -> None:
    """Fit a model of the vehicle that flew a log: a PX4 ULog, an ArduPilot DataFlash .BIN or a
    `slflc fly` CSV (told apart by content).

    A real autopilot's log: airborne segments, the attitude's total delay and lag per axis,
    hover thrust, battery loss, drag and wind, the estimate's noise, each with its bootstrap
    spread, validated on the held-out rest of each flight beside two baselines. An slflc log:
    also the replay through the simulator. Writes DIR/scenario.toml (flies in `slflc simulate`
    and `slflc sitl`), DIR/vehicle.toml and DIR/identification.json.
    """
    from slflc.vehicle.logs.read import log_format

    scenario = scenario_from(scenario_file)
    if log_format(log_file) != "csv":
        from slflc.vehicle import log_identification
        from slflc.vehicle.logs.read import read_flight

        table = read_flight(log_file)
        result = log_identification.identify_log(table, holdout)
        tables, warnings = log_identification.scenario_tables(result, scenario, mass)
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
        for warning in warnings + result["warnings"]:
            click.echo(f"warning: {warning}", err=True)
        for law, reason in result["refused_laws"].items():
            click.echo(f"warning: {law} left out of the identified scenario's controllers: {reason}",
                       err=True)
        click.echo(f"wrote {path}, {out_dir}/vehicle.toml, {out_dir}/identification.json, {out_dir}/figures/")
        return

    from slflc.experiments import identification
    from slflc.vehicle import flight_log

    law = fly_law(scenario, law, str(scenario_file or "scenario"))
    result = identification.identify(flight_log.read_log(log_file), scenario, law, mass)
    path = identification.write(result, scenario, out_dir)
    td, att = result.thrust_drag, result.attitude
    click.echo(f"hover thrust {td.hover_thrust:.4f} (believed {result.believed_hover_thrust:.4f}), "
               f"drag {td.drag_per_mass:.4f} /s per kg, attitude beyond the simulator's: "
               f"{att.delay * 1000:.1f} ms delay and {att.time_constant * 1000:.1f} ms lag "
               f"(replay RMS {math.degrees(result.attitude_rms_error):.2f} deg), velocity noise "
               f"{result.velocity_noise:.4f} m/s")
    for table, keys in result.tables.items():
        click.echo(f"[{table}] " + ", ".join(f"{k} = {v:.5g}" for k, v in keys.items()))
    for warning in result.warnings:
        click.echo(f"warning: {warning}", err=True)
    click.echo(f"wrote {path}, {out_dir}/vehicle.toml, {out_dir}/identification.json")


@main.command()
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


@main.command()
@out_option("calibration", "Folder for the study, calibrated.toml, calibration.json and figures.")
@click.option("--trials", type=click.IntRange(1, 100_000), default=300, show_default=True,
              help="Optuna trials to run now (a rerun on the same folder adds to its study).")
@click.option("--sampler-seed", "sampler_seed", type=click.IntRange(min=0, max=2**32 - 1),
              default=0, show_default=True, help="Seed of Optuna's sampler (the flights' seeds "
              "are 1 and 2).")
@click.option("--storage", default=None,
              help="An Optuna storage URL (default: sqlite:///DIR/calibration.db).")
@fail_on_value_error
def calibrate(out_dir, trials, sampler_seed, storage) -> None:
    """Fit the [unmodelled] dynamics so that the simulated FLC flies the paper's FLC numbers.

    Optuna searches the set-point delay, attitude-loop lag, level wander, vibration and battery
    thrust loss for the three cases' FLC mean Euclidean and |z| errors (seeds 1 and 2); SL-FLC
    is never flown. Writes DIR/calibrated.toml (an [unmodelled] table: copy it to
    python/slflc/scenario/vehicle_models/calibrated.toml to ship it as vehicle_model = "calibrated"),
    DIR/calibration.json and DIR/figures/.
    """
    from slflc.paper import calibration

    result = calibration.calibrate(out_dir, trials=trials, sampler_seed=sampler_seed,
                                   storage=storage, progress=sys.stderr.isatty())
    click.echo(f"objective {result.objective:.4f} after {result.trials} trials (idealised "
               f"{calibration.objective(result.ideal):.4f})")
    for key, value in result.parameters.items():
        click.echo(f"  {key} = {value:.4g}")
    click.echo("FLC (m): case metric paper idealised calibrated")
    for (case, metric), paper in calibration.TARGETS.items():
        click.echo(f"  {case} {metric} {paper:.4f} {result.ideal[(case, metric)]:.4f} "
                   f"{result.fitted[(case, metric)]:.4f}")
    click.echo(f"wrote {out_dir}/calibrated.toml, {out_dir}/calibration.json, {out_dir}/figures/")


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Fewer repetitions (for smoke tests).")
@fail_on_value_error
def bench(as_json: bool, quick: bool) -> None:
    """Measure the speed of the core, the binding and the studies."""
    from slflc.cli import bench as benchmarks

    figures = benchmarks.run(quick=quick)
    if as_json:
        click.echo(json.dumps(figures))
    else:
        for key, value in figures.items():
            click.echo(f"{key:>24}: {value:.4g}" if isinstance(value, float) else f"{key:>24}: {value}")


if __name__ == "__main__":
    sys.exit(main())
