"""Noise levels measured on flight logs (slflc.vehicle.measured_noise): the estimators recover a
known white noise, are upper bounds when the vehicle also manoeuvres, and on the real flights
give the levels that bound `slflc calibrate --noise-from`."""

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from slflc.core.errors import InputError
from slflc.vehicle import measured_noise as mn
from slflc.vehicle.logs.segments import Segment
from slflc.vehicle.logs.table import FlightTable

ROOT = Path(__file__).resolve().parents[2]
LOGS = Path(os.environ.get("SLFLC_FLIGHT_LOGS", ROOT.parent / "shared" / "flight-logs"))


def table(gyro_sigma=0.0, velocity_sigma=0.0, manoeuvre=0.0, seed=3, duration=120.0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration, 0.1)                     # a 10 Hz estimate
    v = manoeuvre * np.sin(2 * np.pi * 0.2 * t)           # a 0.2 Hz swing
    frame = pd.DataFrame({"time": t, "vx": v + velocity_sigma * rng.standard_normal(len(t)),
                          "vy": velocity_sigma * rng.standard_normal(len(t))})
    tg = np.arange(0.0, duration, 0.02)                   # a 50 Hz gyro
    rates = gyro_sigma * rng.standard_normal((len(tg), 3))
    rates[:, 0] += manoeuvre * np.sin(2 * np.pi * 0.2 * tg)
    return FlightTable("synthetic", "test", "none", frame, {}, gyro=(tg, rates))


@pytest.fixture
def segments():
    return [Segment(start=50, stop=1150, t0=5.0, t1=115.0, ground=0.0, modes=[])]


def test_white_noise_is_recovered(segments):
    tab = table(gyro_sigma=0.2, velocity_sigma=0.03)
    # the gyro's 0.5 s moving mean removes 1/25 of a white noise's variance at 50 Hz
    assert mn.gyro_vibration(tab, segments) == pytest.approx(0.2 * np.sqrt(1 - 1 / 25), rel=0.05)
    assert mn.velocity_noise(tab, segments) == pytest.approx(0.03, rel=0.05)


def test_a_slow_manoeuvre_adds_little_and_never_lowers_the_level(segments):
    quiet, moving = table(0.1, 0.01), table(0.1, 0.01, manoeuvre=1.0)
    assert mn.gyro_vibration(moving, segments) >= mn.gyro_vibration(quiet, segments)
    assert mn.gyro_vibration(moving, segments) == pytest.approx(0.1, rel=0.1)
    assert mn.velocity_noise(moving, segments) >= mn.velocity_noise(quiet, segments)


def test_a_log_without_a_gyro_has_no_gyro_level(segments):
    tab = table(0.1, 0.01)
    tab.gyro = None
    assert mn.gyro_vibration(tab, segments) is None
    assert mn.velocity_noise(tab, segments) is not None


def test_no_usable_flight_is_one_line(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("nothing\n")
    with pytest.raises(InputError, match="--noise-from: no usable flight"):
        mn.bounds([bad])


@pytest.mark.slow
@pytest.mark.skipif(not LOGS.is_dir(), reason=f"no real flight logs at {LOGS}")
def test_real_flights_vibrate_less_than_the_old_calibration_assumed():
    """The fit to the paper's five numbers alone took 0.745 rad/s of gyro vibration; none of the
    real ArduCopter flights shows a third of it (issue: the calibrated vehicle's noise is not a
    real vehicle's)."""
    found, levels, skipped = mn.bounds(mn.logs_in([LOGS / "ardupilot"]))
    assert len(levels) == 5 and len(skipped) == 1 and "diverged" in skipped[0]
    assert all(0.01 < m["gyro_vibration"] < 0.745 / 3 for m in levels)
    assert found["gyro_vibration"][0] == max(m["gyro_vibration"] for m in levels)
