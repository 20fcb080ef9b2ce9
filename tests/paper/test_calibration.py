"""The unmodelled dynamics, `slflc calibrate` and `slflc identify`: each effect against what
physics predicts, the calibration against the paper's FLC figures it was fitted to (and only
those), and identification recovering a vehicle with known parameters from its own MAVLink log."""

import math
import subprocess
import sys

import numpy as np
import pytest

from slflc.paper import calibration
from slflc.sim import flight
from slflc.scenario.schema import ScenarioError, vehicle_model_preset
from slflc.scenario.files import parse_scenario

from loopback import start_pair

G = flight.GRAVITY


def hover(**unmodelled):
    return parse_scenario({"duration": 30.0, "controllers": ["flc"], "unmodelled": unmodelled,
                           "trajectory": {"kind": "hover", "center": [0.0, 0.0, 1.5]}})


def test_the_ideal_vehicle_is_the_default_and_unchanged():
    s = parse_scenario({})
    assert s.vehicle_model == "ideal"
    assert all(not v for k, v in s.unmodelled.model_dump().items()
               if k not in ("dropout_duration", "level_wander_time", "rotor_thrust_mismatch"))
    a = flight.simulate(hover(), "flc")
    b = flight.simulate(hover(dropout_duration=0.3, level_wander_time=7.0), "flc")  # all still off
    assert np.array_equal(a.states, b.states)


def test_battery_thrust_loss_gives_flc_the_offset_it_predicts():
    # thrust falls by rate t / 60: a z disturbance of -g rate t / 60, so FLC sags by that / k1_z
    rate = 0.05
    r = flight.simulate(hover(thrust_loss_per_minute=rate), "flc")
    k1z = r.signal("k_z")[0]
    late = r.time > 25.0
    predicted = -G * rate * r.time[late] / 60.0 / k1z
    sag = r.state("z")[late] - 1.5
    assert np.mean(sag) == pytest.approx(np.mean(predicted), rel=0.1)


def test_velocity_noise_adds_its_standard_deviation_to_the_estimate():
    quiet = flight.simulate(hover(), "flc")
    noisy = flight.simulate(hover(velocity_noise=0.05), "flc")
    err = lambda r: np.std(r.signal("vx_est") - r.state("vx"))  # noqa: E731
    assert math.sqrt(err(noisy) ** 2 - err(quiet) ** 2) == pytest.approx(0.05, rel=0.1)


def test_a_slow_level_wander_moves_flc_by_g_sigma_over_k1():
    # the autopilot levels to a tilt that wanders slowly (40 s): a horizontal acceleration of
    # g sigma that FLC answers with an offset of g sigma / k1 (RMS over the flight, per axis)
    sigma = 0.02
    s = parse_scenario({"duration": 300.0, "controllers": ["flc"],
                        "unmodelled": {"level_wander": sigma, "level_wander_time": 40.0},
                        "trajectory": {"kind": "hover", "center": [0.0, 0.0, 1.5]}})
    r = flight.simulate(s, "flc")
    k1x = r.signal("k_x")[0]
    rms = math.sqrt(np.mean((r.state("x") - np.mean(r.state("x"))) ** 2))
    assert rms == pytest.approx(G * sigma / k1x, rel=0.5)


def test_set_point_delay_delays_the_attitude_response():
    def lag(r):
        u, y = r.signal("pitch_cmd"), r.signal("pitch")
        shifts = range(0, 40)
        return max(shifts, key=lambda k: np.dot(u[: len(u) - k] - u.mean(), y[k:] - y.mean()))

    base = parse_scenario({"duration": 30.0, "trajectory": {"kind": "figure_eight"}})
    late = parse_scenario({"duration": 30.0, "trajectory": {"kind": "figure_eight"},
                           "unmodelled": {"setpoint_delay": 0.1}})
    extra = (lag(flight.simulate(late, "flc")) - lag(flight.simulate(base, "flc"))) * 0.01
    assert extra == pytest.approx(0.1, abs=0.021)


def test_the_largest_delays_at_the_highest_rates_fit_their_buffers_and_fly():
    # 0.05 s at 20 kHz (1000 samples) and 0.2 s of set-points at 2 kHz (400): inside the
    # fixed buffers (1024, 512), so every declared value is accepted and delays what it says
    # (FLC alone: with 0.27 s of delay SL-FLC's sampled loop is refused, and flown it diverges)
    s = parse_scenario({"duration": 1.0, "physics_hz": 20000.0, "attitude_hz": 2000.0,
                        "controllers": ["flc"],
                        "unmodelled": {"attitude_delay": 0.05, "setpoint_delay": 0.15,
                                       "setpoint_jitter": 0.05}})
    assert flight.simulate(s, "flc").status == "completed"


def test_vehicle_model_picks_the_shipped_preset_and_a_key_overrides_it():
    preset = vehicle_model_preset("calibrated")
    assert set(preset) == set(calibration.FITTED)
    s = parse_scenario({"vehicle_model": "calibrated", "unmodelled": {"setpoint_delay": 0.0}})
    assert s.unmodelled.setpoint_delay == 0.0
    assert s.unmodelled.level_wander == pytest.approx(preset["level_wander"])
    with pytest.raises(ScenarioError, match="vehicle_model"):
        parse_scenario({"vehicle_model": "real"})


def test_the_shipped_calibration_brings_flc_closer_to_the_paper():
    ideal = calibration.objective(calibration.flc_figures({}))
    fitted = calibration.objective(calibration.flc_figures(vehicle_model_preset("calibrated")))
    assert fitted < 0.25 * ideal


@pytest.mark.slow
def test_calibrate_flies_only_flc_and_writes_a_preset_that_loads(tmp_path, monkeypatch):
    flown = set()
    simulate_many = flight.simulate_many

    def spy(runs, *a, **k):
        runs = list(runs)
        flown.update(run[1] for run in runs)
        return simulate_many(runs, *a, **k)

    monkeypatch.setattr(calibration.flight, "simulate_many", spy)
    result = calibration.calibrate(tmp_path, trials=3, seeds=(1,), progress=False)
    assert flown == {"flc"}  # the fit never looks at SL-FLC
    assert result.trials == 3
    import tomllib

    table = tomllib.loads((tmp_path / "calibrated.toml").read_text())["unmodelled"]
    # a valid [unmodelled] table (after 3 trials of random delays, SL-FLC's sampled loop may be
    # refused on it: that verdict is the stability check's, tested on its own)
    parse_scenario({"unmodelled": table}, sampled_check=False)
    again = calibration.calibrate(tmp_path, trials=2, seeds=(1,), progress=False)
    assert again.trials == 5  # resumed from its SQLite study
    assert (tmp_path / "figures" / "calibration_history.png").exists()


def test_identify_recovers_a_vehicle_from_its_own_mavlink_log(tmp_path, processes):  # noqa: F811
    """The slflc CSV goes through the flight table and the identification that PX4 and ArduPilot
    logs do: the known vehicle (flown by the simulated autopilot over MAVLink) is recovered."""
    import json

    from slflc.scenario.files import load_scenario
    from slflc.vehicle import log_identification as li
    from slflc.vehicle.logs.read import read_flight

    truth = {"setpoint_delay": 0.03, "attitude_time_constant": 0.08, "velocity_noise": 0.02,
             "thrust_loss_per_minute": 0.04}
    common = ('duration = 30.0\n[trajectory]\nkind = "figure_eight"\ncenter = [0.0, 0.0, 1.5]\n')
    flown = tmp_path / "flown.toml"
    flown.write_text('name = "flown"\n' + common)
    vehicle = tmp_path / "vehicle.toml"
    vehicle.write_text('name = "vehicle"\n' + common + "[vehicle]\nlinear_drag = 0.4\n[unmodelled]\n"
                       + "".join(f"{k} = {v}\n" for k, v in truth.items()))
    log = tmp_path / "flight.csv"
    # the simulated autopilot flies the true vehicle (hover thrust 0.55); the runtime believes
    # the scenario's 0.5 and the idealised vehicle
    _, fly, _ = start_pair(processes, str(vehicle), log, ("--lockstep", "--hover-thrust", "0.55"),
                           ("--clock", "vehicle", "--controller", "sl_flc"))
    out, _ = fly.communicate(timeout=120)
    assert fly.returncode == 0, out
    cli = subprocess.run([sys.executable, "-m", "slflc.cli", "identify", str(log), "--scenario",
                          str(flown), "--controller", "sl_flc", "--out", str(tmp_path / "id")],
                         capture_output=True, text=True, timeout=300)
    assert cli.returncode == 0, cli.stdout + cli.stderr
    data = json.loads((tmp_path / "id" / "identification.json").read_text())
    assert data["source"] == "slflc CSV" and data["flown_law"] == "sl_flc"
    assert "velocity_change" in data["validation"]  # held out, as an autopilot's log is
    t = data["tables"]
    assert t["flight"]["hover_thrust"] == pytest.approx(0.55, abs=0.005)
    assert t["vehicle"]["thrust_model_error"] == 0.0  # the hover thrust found is the model
    assert t["vehicle"]["linear_drag"] == pytest.approx(0.4, abs=0.05)
    assert t["unmodelled"]["velocity_noise"] == pytest.approx(0.02, abs=0.003)
    assert t["unmodelled"]["velocity_noise_bandwidth"] == 0.0  # the simulated vehicle's is white
    assert t["unmodelled"]["thrust_loss_per_minute"] == pytest.approx(0.04, abs=0.01)
    # the total lag beyond the simulated vehicle's own loop: the true 0.11 s and the link's cycle
    # (10 ms: the set-point computed at a cycle reaches the vehicle at the next), 0.13 measured
    d, tau = t["unmodelled"]["setpoint_delay"], t["unmodelled"]["attitude_time_constant"]
    assert d + tau == pytest.approx(0.12, abs=0.02)
    # the model flies as the vehicle does: FLC's errors on it are the true vehicle's
    model = flight.metrics(flight.simulate(load_scenario(tmp_path / "id" / "scenario.toml"), "flc"))
    real = flight.metrics(flight.simulate(load_scenario(vehicle), "flc"))
    for key in ("mean_euclidean_error_m", "mean_abs_z_error_m"):
        assert model[key] == pytest.approx(real[key], rel=0.25), key

    # damaged copies of the log: bad rows are left out (the fit holds), what cannot be a log of
    # this flight is one line and exit code 2
    import pandas as pd

    frame = pd.read_csv(log)
    damaged = frame.copy()
    damaged.loc[100:199, "z"] = float("nan")
    damaged.loc[300:309, "vx"] = 1e308
    damaged.to_csv(tmp_path / "damaged.csv", index=False)
    again = li.identify_log(read_flight(tmp_path / "damaged.csv"))
    assert again["thrust_drag_wind"]["hover_thrust"] == pytest.approx(0.55, abs=0.005)
    backwards = frame.copy()
    backwards.loc[500, "time"] = backwards.loc[500, "time"] - 20.0
    text = frame.copy().astype({"x": object})
    text.loc[50, "x"] = "abc"
    for name, bad, message in (("backwards", backwards, "time must increase"),
                               ("text", text, "not a number")):
        path = tmp_path / f"{name}.csv"
        bad.to_csv(path, index=False)
        r = subprocess.run([sys.executable, "-m", "slflc.cli", "identify", str(path), "--scenario",
                            str(flown), "--controller", "sl_flc", "--out", str(tmp_path / name)],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr


@pytest.mark.slow
def test_calibrate_refuses_a_bad_storage_in_one_line(tmp_path):
    for url in ("foo", f"sqlite:///{tmp_path}/missing/dir/x.db"):
        r = subprocess.run([sys.executable, "-m", "slflc.cli", "calibrate", "--trials", "1",
                            "--out", str(tmp_path / "c"), "--storage", url],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2 and "--storage" in r.stderr, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1


def test_identify_refuses_what_is_not_a_log(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    r = subprocess.run([sys.executable, "-m", "slflc.cli", "identify", str(bad)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_remark_12_s_sweep_is_each_rate_s_mean_over_its_seeds():
    """Each row is one rate's flights on every seed: its d_hat oscillation the mean of the
    flights' own, its error the mean over the flights that completed, failures counted."""
    preset = vehicle_model_preset("calibrated")
    rows = calibration.remark12_sweep(preset, values=(0.4, 1.6), seeds=(1, 2, 3))
    assert [r["alpha_d"] for r in rows] == [0.4, 1.6] and all(r["seeds"] == 3 for r in rows)
    for row in rows:
        data = calibration.case_with("case_III", preset, 1).model_dump()
        data["controller"].update(disturbance_learning_rates=(row["alpha_d"],) * 3, allow_unstable=True)
        s = parse_scenario(data, "case_III")
        alone = [flight.simulate(s, "sl_flc", seed) for seed in (1, 2, 3)]
        assert row["d_hat_oscillation"] == pytest.approx(
            np.mean([calibration.d_hat_oscillation(r) for r in alone]))
        assert row["failed"] == sum(not r.completed for r in alone)
        done = [flight.metrics(r)["mean_euclidean_error_m"] for r in alone if r.completed]
        assert row["mean_euclidean_error_m"] == pytest.approx(np.mean(done))
        lo, hi = row["d_hat_oscillation_ci95"]
        assert lo <= row["d_hat_oscillation"] <= hi
    # Remark 12: the calibrated vehicle's d_hat oscillates more at the higher rate
    assert rows[1]["d_hat_oscillation"] > 2 * rows[0]["d_hat_oscillation"]
