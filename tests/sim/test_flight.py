"""The simulated tricopter flown by each law (Section V-A), through the Python API and the CLI."""

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from slflc.sim import flight
from slflc.cli import main
from slflc.scenario.schema import LAWS, Scenario
from slflc.scenario.files import parse_scenario


@pytest.fixture(scope="module")
def eight_shape():
    scenario = Scenario(duration=60.0)
    return {law: flight.simulate(scenario, law) for law in LAWS}


@pytest.mark.parametrize("law", LAWS)
def test_each_law_tracks_the_eight_shape(eight_shape, law):
    r = eight_shape[law]
    assert r.completed, r.exit_status
    m = flight.metrics(r)
    # the bound we state: mean Euclidean error below 5 cm and never above 15 cm
    assert m["mean_euclidean_error_m"] < 0.05
    assert m["max_euclidean_error_m"] < 0.15


def test_learning_keeps_the_nominal_performance(eight_shape):
    flc = flight.metrics(eight_shape["flc"])["mean_euclidean_error_m"]
    sl = flight.metrics(eight_shape["sl_flc"])["mean_euclidean_error_m"]
    assert sl <= 1.10 * flc


def test_the_path_is_the_papers_eight_shape(eight_shape):
    r = eight_shape["flc"]
    x, y = r.signal("x_ref"), r.signal("y_ref")
    assert np.ptp(x) == pytest.approx(2.6, abs=0.01)
    assert np.ptp(y) == pytest.approx(1.3, abs=0.01)
    assert np.allclose(r.signal("z_ref"), 1.5)


def test_commands_stay_inside_their_limits(eight_shape):
    limit = math.radians(35.0)
    for r in eight_shape.values():
        roll, pitch, thrust = r.inputs
        assert np.all(np.abs(roll) <= limit + 1e-12)
        assert np.all(np.abs(pitch) <= limit + 1e-12)
        m = 1.875
        assert np.all(thrust <= 1.95 * m * 9.81 + 1e-9)
        assert np.all(thrust >= 0.1 * m * 9.81 - 1e-9)
        assert np.all(np.isfinite(r.inputs))


def test_only_the_learning_law_changes_its_gains(eight_shape):
    assert np.ptp(eight_shape["flc"].gains, axis=1).max() == 0
    assert np.ptp(eight_shape["sl_flc"].gains, axis=1).max() > 0


def test_sensor_faults_are_caught_and_reported():
    scenario = parse_scenario({"duration": 10, "sensors": {"fault_probability": 0.05}})
    r = flight.simulate(scenario, "sl_flc")
    assert r.completed
    assert r.info["sensor_faults"] > 0
    assert r.info["rejected_estimates"] > 0
    assert r.signal("rejected")[-1] == r.info["rejected_estimates"]
    assert np.all(np.isfinite(r.inputs))


def test_same_seed_same_flight_other_seed_other_noise():
    s = Scenario(duration=5.0)
    a, b = flight.simulate(s, "sl_flc", seed=3), flight.simulate(s, "sl_flc", seed=3)
    c = flight.simulate(s, "sl_flc", seed=4)
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.array_equal(a.states, c.states)


def test_trajectories_have_the_papers_shapes():
    circle = flight.simulate(parse_scenario(
        {"duration": 30, "trajectory": {"kind": "circle_ground", "center": [0, 0, 0.8]}}), "flc")
    z = circle.signal("z_ref")
    assert z.max() == pytest.approx(0.8) and z.min() == pytest.approx(0.125, abs=1e-6)
    sine = flight.simulate(parse_scenario(
        {"duration": 30, "trajectory": {"kind": "vertical_sine", "center": [0, 0, 1.3]}}), "flc")
    assert sine.signal("z_ref").max() == pytest.approx(1.8, abs=1e-3)
    assert sine.signal("z_ref").min() == pytest.approx(0.8, abs=1e-3)


def test_cli_simulate_writes_table_panels_and_summary(tmp_path):
    result = CliRunner().invoke(
        main, ["simulate", "--controller", "sl_flc", "--controller", "flc", "--duration", "8",
               "--trajectory", "hover", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["controllers"]) >= {"flc", "sl_flc"}
    import pandas as pd

    frame = pd.read_parquet(tmp_path / "flight.parquet")
    for column in ("x", "x_ref", "vx", "roll_cmd", "roll", "thrust", "k_u", "d_hat_w", "rotor1", "tilt"):
        assert column in frame
    names = {p.stem for p in (tmp_path / "figures").glob("*.png")}
    assert {"a_path_3d", "b_tracking", "c_errors", "d_velocities", "e_commands_sl_flc",
            "i_disturbance_estimates"} <= names
