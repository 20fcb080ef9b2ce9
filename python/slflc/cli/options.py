"""Options shared by several commands: one name, one meaning, one range everywhere."""

from __future__ import annotations

from pathlib import Path

import click

from slflc import _core
from slflc.cli.errors import ConfigurationError
from slflc.scenario.overrides import FLY_DEFAULT_LAW
from slflc.scenario.schema import LAWS


class FiniteFloat(click.FloatRange):
    """A float option in a range that also refuses NaN and infinities."""

    def convert(self, value, param, ctx):
        import math

        number = super().convert(value, param, ctx)
        if number is not None and not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return number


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


def fly_law_option(fn):
    """``--controller`` of `fly` and `ros2 fly`: the one law they fly (slflc.scenario.overrides.fly_law)."""
    return click.option("--controller", "law", type=click.Choice(LAWS),
                        help="The law to fly. Default: the scenario's controllers if they name one, "
                             f"else {FLY_DEFAULT_LAW} when the scenario names none.")(fn)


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


def scenario_from(path: Path | None, laws=()):
    """The scenario of the file ``path``, or the default one (the 8-shape) for None.

    Parameters
    ----------
    path : pathlib.Path or None
        A scenario file (TOML).
    laws : sequence of str
        The laws the command flies instead of the scenario's controllers (``--controller``): the
        file is then checked as those laws fly it, not as its own controllers would.

    Returns
    -------
    slflc.scenario.schema.Scenario
        The validated scenario (a bad file is an InputError naming it).
    """
    from slflc.scenario.schema import Scenario
    from slflc.scenario.files import load_scenario

    if not path:
        return Scenario()
    if not laws:
        return load_scenario(path)
    from slflc.scenario.files import parse_scenario

    data = load_scenario(path, law_checks=False).model_dump(exclude_unset=True)
    data["controllers"] = list(laws)
    return parse_scenario(data, str(path))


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
