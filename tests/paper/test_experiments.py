"""Section V-B: what the simulation must show with the paper's gains, and scenario validation."""

import json
import textwrap

import numpy as np
import pytest
from click.testing import CliRunner

from slflc.sim import flight
from slflc.report import runs
from slflc.cli import main
from slflc.scenario.schema import LAWS, ScenarioError
from slflc.scenario.files import load_scenario, parse_scenario
from slflc.paper import case_studies
from slflc.paper import second_order


@pytest.fixture(scope="module")
def cases():
    out = {}
    for case in case_studies.CASES:
        scenario = case_studies.load_case(case)
        out[case] = runs.summarize(runs.fly_all(scenario, ["flc", "sl_flc"]))
    return out


def test_case_I_sl_flc_cuts_the_z_error_by_60_percent(cases):
    assert cases["case_I"]["improvement_pct"]["mean_abs_z_error"] >= 60.0


def test_case_II_sl_flc_cuts_the_z_error_by_25_percent(cases):
    assert cases["case_II"]["improvement_pct"]["mean_abs_z_error"] >= 25.0


def test_case_III_sl_flc_cuts_the_euclidean_error_by_40_percent(cases):
    assert cases["case_III"]["improvement_pct"]["mean_euclidean_error"] >= 40.0


def test_every_case_flight_completes(cases):
    for summary in cases.values():
        for law in ("flc", "sl_flc"):
            assert summary[law]["exit_status"].startswith("completed")


def test_fc_errors_accumulate_with_each_drop_and_sl_flc_recovers():
    scenario = case_studies.load_case("case_I")
    drops = scenario.disturbances.payload_drops.times
    flc, sl = flight.simulate(scenario, "flc"), flight.simulate(scenario, "sl_flc")

    def z_error_before(r, t):  # mean |z| error over the 3 s before t
        keep = (r.time > t - 3) & (r.time < t)
        return flight.abs_z_error(r)[keep].mean()

    ends = drops[1:] + [scenario.duration]
    flc_levels = [z_error_before(flc, t) for t in ends]
    assert all(b > a for a, b in zip(flc_levels, flc_levels[1:]))  # accumulates (Fig. 7c)
    sl_levels = [z_error_before(sl, t) for t in ends]
    assert max(sl_levels) < 0.03  # learning brings it back before the next drop


def test_statistics_sl_flc_grows_less_than_flc():
    for jobs in (case_studies.mass_drop_runs(runs=2), case_studies.wind_runs(runs=2)):
        results = [case_studies.fly_statistics_run(j, law) for j in jobs for law in ("flc", "sl_flc")]
        levels = list(dict.fromkeys(j.level for j in jobs))
        grouped = case_studies.group_statistics(results, levels, ["flc", "sl_flc"])
        assert case_studies.growth(grouped, "sl_flc") < 0.5 * case_studies.growth(grouped, "flc")
        assert case_studies.growth(grouped, "flc") > 0


def test_statistics_runs_vary_seed_and_drop_time():
    jobs = case_studies.mass_drop_runs(runs=3)
    assert len({j.scenario["seed"] for j in jobs}) == len(jobs)
    assert len({j.drop_time for j in jobs}) == len(jobs)
    assert len(case_studies.wind_runs(runs=10)) == 30


# ---- scenario validation ---------------------------------------------------------------------

def write(tmp_path, text):
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize(
    "text, expected",
    [
        ("duration = 10\ncolour = 'red'\n", "colour: unknown key"),
        ("[vehicle]\nmass = 'heavy'\n", "vehicle.mass: Input should be a valid number"),
        ("[vehicle]\nmass = -1.0\n", "vehicle.mass: Input should be greater than 0.3"),
        ("[trajectory]\nkind = 'spiral'\n", "trajectory.kind: Input should be"),
        ("[controller]\nposition_gains_desired = [4.5, 4.7]\n", "controller.position_gains_desired"),
        ("[sensors]\nlatency = 5.0\n", "sensors.latency: Input should be less than or equal to 0.2"),
        ("[disturbances.payload_drops]\ntimes = [1.0, 2.0]\nmasses = [0.1]\n",
         "disturbances.payload_drops.masses: Value error, must have as many entries as times (2)"),
        ("duration = [\n", "not valid TOML"),
    ],
)
def test_invalid_scenarios_give_one_line_naming_the_field(tmp_path, text, expected):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert expected in message
    assert "\n" not in message
    result = CliRunner().invoke(main, ["simulate", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert expected in result.output
    assert result.output.count("\n") == 1


def test_the_shipped_scenarios_are_valid_and_as_the_paper():
    one = case_studies.load_case("case_I")
    assert one.controller.disturbance_learning_rates == (0.2, 0.2, 0.25)
    assert sum(one.disturbances.payload_drops.masses) == pytest.approx(0.457)
    two = case_studies.load_case("case_II")
    assert two.vehicle.mass == 1.410 and two.disturbances.ground_effect.enabled
    three = case_studies.load_case("case_III")
    assert three.controller.disturbance_learning_rates == (0.4, 0.4, 0.4)
    for fan in three.disturbances.wind.fans:
        assert 4.2 <= fan.speed_at_origin <= 4.8


@pytest.mark.slow
def test_user_scenario_runs_from_the_cli(tmp_path):
    path = write(tmp_path, """
        name = "mine"
        duration = 6.0
        controllers = ["sl_flc"]
        [trajectory]
        kind = "hover"
        center = [0.0, 0.0, 1.0]
        [disturbances.payload_drops]
        times = [3.0]
        masses = [0.2]
    """)
    result = CliRunner().invoke(main, ["simulate", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["scenario"] == "mine"
    assert list(summary["controllers"]) == ["sl_flc"]


@pytest.mark.slow
def test_reproduce_writes_report_data_and_summary(tmp_path):
    result = CliRunner().invoke(main, ["reproduce", "--out", str(tmp_path), "--no-progress"])
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "summary.json").read_text())
    for case in ("case_I", "case_II", "case_III"):
        for law in LAWS:
            assert summary[case][law]["mean_euclidean_error_m"] > 0
        assert set(summary[case]["improvement_pct"]) == {"mean_euclidean_error", "mean_abs_z_error"}
    assert set(summary["second_order"]) == set(second_order.CONTROLLERS)
    assert len(summary["stats_mass_drop"]) == 4 and len(summary["stats_wind"]) == 3
    for level in summary["stats_mass_drop"].values():
        assert len(level["sl_flc"]) == 10
    html = (tmp_path / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 30  # every figure embedded
    assert "0.1573" in html and "80.05 %" in html      # the paper numbers beside ours
    assert (tmp_path / "report.md").exists()
    for name in ("case_I", "case_II", "case_III", "statistics", "second_order"):
        assert (tmp_path / "data" / f"{name}.parquet").exists()
