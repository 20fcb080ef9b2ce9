"""The flight log of ``slflc fly``: one CSV row per control cycle, written line-buffered so that
every completed row reaches the operating system at once; a process killed with SIGKILL leaves
a log that reads back up to its last cycle (at worst a truncated final line, which is dropped)."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np
import pandas as pd

from slflc import _core
from slflc.sim import flight
from slflc.core.errors import InputError
from slflc.integrations.ros2 import bag

#: The log's columns: the wall clock, the runtime's phase and the autopilot's mode, then every
#: field of the core's flight record that a flight fills (declared once, in flight.hpp).
COLUMNS = ("wall_time", "phase", "mode") + tuple(
    f["name"] for f in _core.flight_record() if f["recorded"] in ("both", "flight"))
TEXT_COLUMNS = {"phase", "mode"}
FLIGHT_LOG_TOPIC = "/slflc/flight_log"  # the log's lines in a ROS 2 bag (std_msgs/String)


class FlightLogWriter:
    """Writes the log of ``slflc fly``: the header at once, then one line-buffered row a cycle.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV file, created (with its folder) or overwritten.

    Raises
    ------
    OSError
        When the file cannot be created.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", buffering=1, newline="")  # line-buffered
        self.tap = None  # also given each line (the header first): a ROS 2 bag's flight_log topic
        self._header = ",".join(COLUMNS) + "\n"
        self._file.write(self._header)

    def tap_into(self, tap) -> None:
        """Give ``tap`` every line of the log from now on, the header first."""
        self.tap = tap
        tap(self._header)

    def write(self, row: dict) -> None:
        """Append one cycle.

        Parameters
        ----------
        row : dict
            Column name -> value; missing columns are written as NaN, names not in
            :data:`COLUMNS` are ignored.

        Raises
        ------
        ValueError
            When the writer is closed, or a numeric column's value is a string that is not a
            number.
        TypeError
            When a numeric column's value cannot be made a float at all (None, say).
        """
        values = []
        for name in COLUMNS:
            v = row.get(name, math.nan)
            values.append(str(v) if name in TEXT_COLUMNS else repr(float(v)))
        line = ",".join(values) + "\n"
        self._file.write(line)
        if self.tap is not None:
            self.tap(line)

    def close(self) -> None:
        """Close the file; closing again does nothing."""
        if not self._file.closed:
            self._file.close()


def increasing_time(t: np.ndarray, source: str = "log", rows=None) -> np.ndarray:
    """``t`` (s), refused in one line unless it increases from row to row (the offboard rows of
    a log, which `identify` fits and `report` plots); ``rows``: each sample's row in the log
    (0-based), which the message names (1-based), where the samples are a subset of it."""
    steps = np.diff(t)
    if not np.all(steps > 0):
        k = int(np.argmax(~(steps > 0)))
        row = int(rows[k]) + 1 if rows is not None else k + 1
        raise InputError(f"{source}: time must increase from row to row (row {row}: {t[k]:g} s, "
                         f"then {t[k + 1]:g} s)")
    return t


def read_log(path: str | Path) -> pd.DataFrame:
    """The log as a table; a final line cut short by a kill is dropped.

    Parameters
    ----------
    path : str or pathlib.Path
        A log written by :class:`FlightLogWriter`, or a ROS 2 bag of ``slflc ros2 fly --bag``
        (whose ``/slflc/flight_log`` topic carries the same lines).

    Returns
    -------
    pandas.DataFrame
        One row a cycle, the columns of :data:`COLUMNS` (and any others the file has).

    Raises
    ------
    OSError
        When the file cannot be read.
    InputError
        When it is not UTF-8 text, not CSV, or lacks a column of :data:`COLUMNS`.
    """
    if bag.is_bag(path):
        text = bag_log_text(path)
    else:
        raw = Path(path).read_bytes()
        if not raw:
            raise InputError(f"{path}: an empty file, not a flight log")
        for magic, kind in ((b"ULog", "a PX4 ULog"), (b"\xa3\x95", "an ArduPilot DataFlash log")):
            if raw.startswith(magic):
                raise InputError(f"{path}: {kind}; this command reads slflc's own logs (the CSV "
                                 "of `slflc fly`, or its bag): `slflc identify` and `slflc replay` "
                                 "read this one")
        try:
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{path}: not a flight log slflc reads (neither an slflc CSV nor a "
                             "PX4 ULog, an ArduPilot DataFlash log or a ROS 2 bag)") from None
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    try:
        frame = pd.read_csv(io.StringIO(text))
    except (pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"{path}: not an slflc flight log ({' '.join(str(exc).split())})") from None
    missing = [c for c in COLUMNS if c not in frame.columns]
    if missing:
        raise InputError(f"{path}: not an slflc flight log: missing column(s) "
                         f"{', '.join(missing[:5])}{' ...' if len(missing) > 5 else ''}")
    if frame.empty:
        raise InputError(f"{path}: the flight log holds no cycle (a header and no rows)")
    for c in COLUMNS:
        if c not in TEXT_COLUMNS and not pd.api.types.is_numeric_dtype(frame[c]):
            bad = next(v for v in frame[c] if not _is_number(v))
            raise InputError(f"{path}: not an slflc flight log: column {c} holds {str(bad)[:20]!r}, "
                             "not a number")
    return frame


def bag_log_text(path) -> str:
    """The CSV text a bag's ``/slflc/flight_log`` topic carries (InputError where it has none)."""
    lines = [msg.data for topic, _, msg in bag.read_messages(path) if topic == FLIGHT_LOG_TOPIC]
    if not lines:
        raise InputError(f"{path}: a ROS 2 bag without {FLIGHT_LOG_TOPIC} (not recorded by "
                         "`slflc ros2 fly --bag`)")
    return "".join(lines)


def _is_number(value) -> bool:
    try:
        float(value)
        return True
    except (TypeError, ValueError):
        return False


def response_from_log(frame: pd.DataFrame, label: str = "flight"):
    """The controlled part of a flight (phase 'offboard', one row per step of the core: a held
    cycle, which repeats the last step's set-point with ``controller_dt`` NaN, is left out) as a
    Response, for panels and metrics.

    Parameters
    ----------
    frame : pandas.DataFrame
        As returned by :func:`read_log`.
    label : str
        The response's label.

    Returns
    -------
    Response
        Status 'completed'; the rotor thrust, which the autopilot does not report, is NaN.

    Raises
    ------
    InputError
        When no cycle was under offboard control.
    """
    stepped = (frame["phase"] == "offboard").to_numpy() & stepped_rows(frame)
    active = frame[stepped]
    if active.empty:
        raise InputError("log: no cycle under offboard control")
    increasing_time(active["time"].to_numpy(dtype=float), rows=np.flatnonzero(stepped))
    columns = {c: active[c].to_numpy(dtype=float) for c in active.columns if c not in TEXT_COLUMNS}
    columns["thrust"] = np.full(len(active), np.nan)  # not measured by the autopilot's messages
    return flight.response_from_columns(label, columns, "completed: flight log")


def stepped_rows(frame: pd.DataFrame) -> np.ndarray:
    """Which rows stepped the core: all but the held cycles (``controller_dt`` NaN) of a log
    whose steps carry their ``controller_dt``; every row of one that has none."""
    dt = frame["controller_dt"].to_numpy(float) if "controller_dt" in frame else np.full(len(frame), np.nan)
    finite = np.isfinite(dt)
    return finite if finite.any() else np.ones(len(frame), bool)


def timing_summary(frame: pd.DataFrame) -> dict:
    """The control loop's timing over the offboard cycles of a log.

    Parameters
    ----------
    frame : pandas.DataFrame
        As returned by :func:`read_log`.

    Returns
    -------
    dict
        Cycles, mean period, jitter (standard deviation and largest), overruns, skipped, held and
        caught-up cycles, largest compute time (s) and commanded tilt (deg); empty when no
        offboard cycle has a finite period.
    """
    steps = frame[frame["phase"] == "offboard"]
    # one row per controller step: the rows of one cycle share its wall time
    active = steps.drop_duplicates("wall_time", keep="last")
    period = active["loop_period"].to_numpy(dtype=float)
    period = period[np.isfinite(period)]
    if period.size == 0:
        return {}
    return {
        "cycles": int(len(active)),
        "mean_period_s": float(period.mean()),
        "jitter_std_s": float(active["loop_jitter"].std()),
        "max_abs_jitter_s": float(active["loop_jitter"].abs().max()),
        "overruns": int(active["overruns"].max()),
        "skipped": int(active["skipped"].max()),
        "held": int(active["held"].max()),
        "caught_up": int(active["caught_up"].max()),
        "max_compute_time_s": float(active["compute_time"].max()),
        "max_tilt_cmd_deg": float(np.degrees(steps["tilt_cmd"].max())),
    }
