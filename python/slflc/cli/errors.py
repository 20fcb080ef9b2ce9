"""How the command line ends: one line for bad input (exit 2), a failed flight (exit 1) or a bug
(exit 1, "internal error"), never a traceback."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from slflc.sim.status import BAD_INPUT, COMPLETED, FAILED, flight_exit_code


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
