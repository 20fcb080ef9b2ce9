"""Logs that `report` and `identify` refuse in one line: a header with no rows, time that goes
back (both commands the same way); and `fly` refusing a link no autopilot can reach."""

import subprocess
import sys

import pandas as pd
import pytest

from slflc.scenario.schema import Scenario
from slflc.sim import flight
from slflc.vehicle.flight_log import COLUMNS, FlightLogWriter

pytestmark = pytest.mark.slow  # the CLI in subprocesses on damaged logs


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "slflc.cli", *args], capture_output=True,
                          text=True, timeout=120)


def one_line_error(r, *needles):
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr and "internal error" not in r.stderr
    for needle in needles:
        assert needle in r.stderr, r.stderr


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """A log as `slflc fly` writes it: a simulated FLC flight's record, every cycle offboard."""
    path = tmp_path_factory.mktemp("log") / "flight.csv"
    frame = flight.simulate(Scenario(duration=3.0), "flc").to_pandas()
    writer = FlightLogWriter(path)
    for _, row in frame.iterrows():
        writer.write({**{c: row[c] for c in COLUMNS if c in frame.columns},
                      "wall_time": row["time"], "phase": "offboard", "mode": "OFFBOARD",
                      "thrust_normalised": 0.5})
    writer.close()
    return path


def test_a_log_with_a_header_and_no_rows_is_one_line_for_report_and_identify(tmp_path):
    empty = tmp_path / "empty.csv"
    FlightLogWriter(empty).close()
    assert empty.read_text().count("\n") == 1  # the header only
    for command in ("report", "identify"):
        r = run_cli(command, str(empty), "--out", str(tmp_path / command))
        one_line_error(r, f"{empty}: the flight log holds no cycle (a header and no rows)")


def test_report_refuses_time_that_goes_back_as_identify_does(tmp_path, log):
    assert run_cli("report", str(log), "--out", str(tmp_path / "ok")).returncode == 0
    frame = pd.read_csv(log)
    frame.loc[100, "time"] -= 0.5
    back = tmp_path / "back.csv"
    frame.to_csv(back, index=False)
    report = run_cli("report", str(back), "--out", str(tmp_path / "report"))
    identify = run_cli("identify", str(back), "--out", str(tmp_path / "identify"))
    one_line_error(report, "time must increase from row to row (row 100: ")
    one_line_error(identify, "time must increase from row to row")
    assert not (tmp_path / "report" / "summary.json").exists()


def test_held_cycles_are_left_out_of_the_flight_as_report_and_identify_read_it(log):
    """A cycle without a fresh estimate repeats the last step (its time, controller_dt NaN): the
    flight read from the log is its steps, and the held rows change nothing of it."""
    from slflc.vehicle.flight_log import read_log, response_from_log

    frame = read_log(log)
    frame["controller_dt"] = 0.01
    held = frame.iloc[[50, 120, 121]].assign(controller_dt=float("nan"))
    with_held = pd.concat([frame, held]).sort_index(kind="stable").reset_index(drop=True)
    plain, read = response_from_log(frame), response_from_log(with_held)
    assert len(read.time) == len(plain.time) == len(frame)
    assert flight.metrics(read) == flight.metrics(plain)


@pytest.mark.parametrize("option", ["--connection", "--mocap"])
def test_fly_refuses_udpin_on_port_0(tmp_path, option):
    args = ["fly", "--log", str(tmp_path / "f.csv"), "--duration", "1"]
    if option == "--mocap":
        args += ["--connection", "udpin:127.0.0.1:14999"]
    r = run_cli(*args, option, "udpin:127.0.0.1:0")
    one_line_error(r, f"error: {option}: port 0 in udpin:127.0.0.1:0 listens on a port the system picks")


def test_a_fly_log_reads_as_a_flight_table_without_its_cycles_that_did_not_step(tmp_path, log):
    """`slflc fly` ends its log with a hand-back row that has no estimate (time NaN); that row,
    the cycles before offboard and held ones are no samples of the flight table (`slflc replay`
    reads it), a damaged field is read as missing, and the height is z (the ground at z = 0)."""
    import numpy as np

    from slflc.vehicle.logs.read import read_flight

    frame = pd.read_csv(log)
    frame["controller_dt"] = 0.01
    frame.loc[40, "vx"] = 1e308
    tail = frame.iloc[[-1]].assign(phase="handback_hold", time=float("nan"), controller_dt=float("nan"))
    held = frame.iloc[[10]].assign(controller_dt=float("nan"))
    damaged = pd.concat([frame.iloc[:11], held, frame.iloc[11:], tail]).reset_index(drop=True)
    path = tmp_path / "flight.csv"
    damaged.to_csv(path, index=False)
    tab = read_flight(path).frame
    assert len(tab) == len(frame) and np.all(np.diff(tab["time"]) > 0)
    assert np.isnan(tab["vx"].iloc[40]) and np.isfinite(tab["vx"].drop(index=40)).all()
    assert np.array_equal(tab["height"].to_numpy(), tab["z"].to_numpy())
