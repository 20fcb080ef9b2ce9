"""The commands' exit codes, and the one place that reads a flight's exit status as one.

Every command exits with

- 0 (``COMPLETED``): the flight completed, or was ended on purpose (a signal, the pilot);
- 1 (``FAILED``): the flight failed (a crash, a divergence, a failsafe), or an internal error;
- 2 (``BAD_INPUT``): bad input (a scenario, an option, a path, a connection).

A flight's exit status is today a sentence whose first words say how it ended ("completed: ...",
"crashed: ...", "diverged: ...", "invalid configuration: ...", "failsafe: ...", "refused: ...");
:func:`flight_exit_code` is the only function that parses it.
"""

from __future__ import annotations

COMPLETED = 0
FAILED = 1
BAD_INPUT = 2

_ENDED_WELL = ("completed", "stopped by", "interrupted by", "pilot took control")
_BAD_INPUT = ("invalid configuration: ", "refused: ")


def flight_exit_code(status: str) -> int:
    """The exit code of a flight that ended with ``status``.

    Parameters
    ----------
    status : str
        The flight's exit status as the simulation, the MAVLink simulator or the runtime reports
        it, e.g. ``"completed: reached the end time"`` or ``"crashed: hit the ground at t = 0.5 s"``.

    Returns
    -------
    int
        ``COMPLETED`` for a flight that completed or was ended on purpose, ``BAD_INPUT`` for a
        configuration the core or the autopilot refused, ``FAILED`` for anything else: a crash, a
        divergence, a failsafe, and any status not known to be a success.
    """
    if status.startswith(_ENDED_WELL):
        return COMPLETED
    if status.startswith(_BAD_INPUT):
        return BAD_INPUT
    return FAILED


def flight_failed(status: str) -> bool:
    """Whether a flight that ended with ``status`` failed (exit code 1).

    Parameters
    ----------
    status : str
        The flight's exit status (see :func:`flight_exit_code`).

    Returns
    -------
    bool
        True for a crash, a divergence, a failsafe or an unknown ending.
    """
    return flight_exit_code(status) == FAILED
