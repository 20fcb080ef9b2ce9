"""Campaigns: the expansion of designs, one row a flight wherever it flies, resume after a kill,
failed flights recorded, bad campaign files refused in one line."""

import json
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pandas as pd
import pytest

from slflc.experiments import campaign as campaigns, campaign_spec, campaign_store

SMALL = """
name = "small"
scenario = "case_III_wind.toml"
controllers = ["flc", "sl_flc"]
[set]
duration = 5.0
[factors."disturbances.wind.fans.speed_at_origin"]
values = [3.5, 5.5]
[factors.seed]
values = [1, 2]
"""


def write(tmp_path, text, name="campaign.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def comparable(rows: pd.DataFrame) -> pd.DataFrame:
    """The rows without the one column that is the machine's (wall time), sorted by hash."""
    return rows.drop(columns=["flight_s"]).sort_values("hash").reset_index(drop=True)


def test_grid_expands_every_combination_for_every_law(tmp_path):
    campaign = campaign_spec.load_campaign(write(tmp_path, SMALL))
    flights = campaign_spec.expand(campaign)
    assert len(flights) == 2 * 2 * 2
    assert len({f.hash for f in flights}) == len(flights)
    speeds = {f.factors["disturbances.wind.fans.speed_at_origin"] for f in flights}
    assert speeds == {3.5, 5.5}
    # an un-indexed key under a list of tables sets every fan
    assert all(len({fan["speed_at_origin"] for fan in f.scenario["disturbances"]["wind"]["fans"]}) == 1
               for f in flights)
    assert all(f.scenario["duration"] == 5.0 for f in flights)


def test_each_flight_sets_its_own_scenario_and_leaves_the_base_as_it_was(tmp_path):
    """The flights share the base scenario's tables until a factor sets one (set_path copies
    what it changes): setting the fans' speed of one flight changes no other flight, nor the
    base."""
    campaign = campaign_spec.load_campaign(write(tmp_path, SMALL))
    base = json.dumps(campaign.base, sort_keys=True)
    flights = campaign_spec.expand(campaign)
    assert json.dumps(campaign.base, sort_keys=True) == base
    for f in flights:
        fans = f.scenario["disturbances"]["wind"]["fans"]
        assert {fan["speed_at_origin"] for fan in fans} == {f.factors["disturbances.wind.fans.speed_at_origin"]}
        assert f.scenario["seed"] == f.factors["seed"]


def test_latin_hypercube_puts_one_point_in_each_stratum(tmp_path):
    path = write(tmp_path, """
        scenario = "case_III_wind.toml"
        controllers = ["sl_flc"]
        [design]
        kind = "lhs"
        size = 7
        seed = 3
        [factors."controller.disturbance_learning_rates[2]"]
        low = 0.1
        high = 0.8
        [factors."sensors.position_noise"]
        low = 0.0
        high = 0.01
    """)
    points = campaign_spec.design_points(campaign_spec.load_campaign(path))
    assert len(points) == 7
    for key, (low, high) in {"controller.disturbance_learning_rates[2]": (0.1, 0.8),
                             "sensors.position_noise": (0.0, 0.01)}.items():
        strata = sorted(int((p[key] - low) / (high - low) * 7) for p in points)
        assert strata == list(range(7))


@pytest.mark.parametrize("factors, expected", [
    ({1: 0.05}, [0.02, 0.05, 0.03]),              # an index sets one axis only
    ({0: 0.05, 2: 0.07}, [0.05, 0.02, 0.07]),     # two entries of one list: both are kept
])
def test_per_axis_index_sets_one_axis_only(tmp_path, factors, expected):
    tables = "".join(f'[factors."controller.position_learning_rates[{i}]"]\nvalues = [{v}]\n'
                     for i, v in factors.items())
    path = write(tmp_path, f'scenario = "case_III_wind.toml"\ncontrollers = ["sl_flc"]\n{tables}')
    (flight,) = campaign_spec.expand(campaign_spec.load_campaign(path))
    assert flight.scenario["controller"]["position_learning_rates"] == expected


@pytest.mark.slow
def test_two_worker_cluster_and_an_existing_scheduler_give_the_same_rows_as_serial(tmp_path):
    campaign = campaign_spec.load_campaign(write(tmp_path, SMALL))
    serial = campaigns.run_campaign(campaign, tmp_path / "serial", "serial", progress=False)
    cluster = campaigns.run_campaign(campaign, tmp_path / "cluster", None, workers=2, progress=False)
    assert cluster.engine == "a LocalCluster of 2 workers"
    assert serial.flown == cluster.flown == 8
    a, b = comparable(serial.rows), comparable(cluster.rows)
    assert list(a["hash"]) == sorted(f.hash for f in campaign_spec.expand(campaign))
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    assert (a["exit_code"] == 0).all()
    # the same campaign on an existing cluster, reached through its scheduler's address
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as existing:
        remote = campaigns.run_campaign(campaign, tmp_path / "remote", existing.scheduler_address,
                                        progress=False)
    assert remote.engine == f"the Dask scheduler at {existing.scheduler_address} (2 workers)"
    pd.testing.assert_frame_equal(a, comparable(remote.rows), check_exact=True)
    # the rows are physics, not placeholders: SL-FLC beats FLC on every grid point here
    pivot = a.pivot_table(index=["seed", "disturbances.wind.fans.speed_at_origin"],
                          columns="controller", values="mean_euclidean_error_m")
    assert (pivot["sl_flc"] < pivot["flc"]).all()


def test_the_rows_are_the_same_whether_the_flights_keep_their_time_series(tmp_path):
    """Without time series a flight records only what its row's metrics read
    (campaign_flight.METRIC_COLUMNS): the rows are the whole record's, to the bit."""
    campaign = campaign_spec.load_campaign(write(tmp_path, SMALL))
    kept = campaign_spec.load_campaign(write(tmp_path, SMALL + "[output]\ntime_series = true\n",
                                             "kept.toml"))
    lean = campaigns.run_campaign(campaign, tmp_path / "lean", "serial", progress=False)
    full = campaigns.run_campaign(kept, tmp_path / "full", "serial", progress=False)
    assert len(list((tmp_path / "full").rglob("*.parquet"))) > len(list((tmp_path / "lean").rglob("*.parquet")))
    a, b = ([rows.drop(columns=["flight_s", "hash"]).sort_values("index").reset_index(drop=True)
             for rows in (lean.rows, full.rows)])
    pd.testing.assert_frame_equal(a, b, check_exact=True)


KILLER = """
import os, signal, sys
from slflc.experiments import campaign as campaigns, campaign_spec

campaign = campaign_spec.load_campaign(sys.argv[1])
def kill_after_two(row, writer):
    if writer.written >= 2:
        os.kill(os.getpid(), signal.SIGKILL)
campaigns.run_campaign(campaign, sys.argv[2], "serial", progress=False, flush_rows=1,
                       on_row=kill_after_two)
"""


def test_a_killed_campaign_resumes_without_repeating_finished_flights(tmp_path):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    killer = tmp_path / "killer.py"
    killer.write_text(KILLER)
    proc = subprocess.run([sys.executable, str(killer), str(path), str(out)], timeout=120)
    assert proc.returncode == -signal.SIGKILL
    before = campaign_store.done_hashes(out)
    assert len(before) == 2
    assert not list((out / "flights").rglob(".*.tmp"))  # no half-written part file

    campaign = campaign_spec.load_campaign(path)
    flown = []
    result = campaigns.run_campaign(campaign, out, "serial", progress=False,
                                    on_row=lambda row, writer: flown.append(row["hash"]))
    assert result.skipped == 2 and result.flown == 6
    assert not set(flown) & before
    assert len(result.rows) == 8 and result.rows["hash"].is_unique
    fresh = campaigns.run_campaign(campaign, tmp_path / "fresh", "serial", progress=False)
    pd.testing.assert_frame_equal(comparable(result.rows), comparable(fresh.rows), check_exact=True)


def test_failed_and_refused_flights_are_recorded_and_the_campaign_goes_on(tmp_path):
    # a rotor 50 % weaker than the mixer believes cannot lift the vehicle: it crashes; an SL-FLC
    # that learns d_hat a thousand times faster than the paper is refused by the stability check
    path = write(tmp_path, """
        scenario = "case_III_wind.toml"
        controllers = ["sl_flc"]
        [set]
        duration = 5.0
        [design]
        kind = "zip"
        [factors."vehicle.thrust_model_error"]
        values = [0.0, -0.5, 0.0]
        [factors."controller.disturbance_learning_rates"]
        values = [0.4, 0.4, 400.0]
    """)
    result = campaigns.run_campaign(campaign_spec.load_campaign(path), tmp_path / "out", "serial",
                                    progress=False)
    rows = result.rows.sort_values("index").reset_index(drop=True)
    assert list(rows["exit_code"]) == [0, 1, 2]
    assert rows.loc[1, "exit_status"].startswith(("crashed", "diverged"))
    assert rows.loc[2, "exit_status"].startswith("refused: ")
    assert "controller.disturbance_learning_rates" in rows.loc[2, "exit_status"]
    assert np.isnan(rows.loc[2, "mean_euclidean_error_m"])
    assert result.failed == 1 and result.refused == 1
    # the command writes everything, then exits 1 for the failed flight, in one line
    out = run_cli("campaign", str(path), "--out", str(tmp_path / "cli"), "--serial", "--no-progress")
    assert out.returncode == 1
    assert out.stderr.startswith("failed: 1 of 3 flights failed (the first: sl_flc #1: ")
    assert out.stderr.count("\n") == 1
    assert (tmp_path / "cli" / "report.html").is_file()


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "slflc.cli", *args], capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("factor, expected", [
    ('[factors."controller.learning_rate"]\nvalues = [1.0]', "factors.controller.learning_rate: unknown key"),
    ('[factors."controller.position_learning_rates"]\nlow = 0.0\nhigh = 2000.0\nlevels = 2',
     "factors.controller.position_learning_rates: controller.position_learning_rates.0: Input should be less than or equal to 1000"),
    ('[factors."vehicle.mass"]\nlow = 2.0\nhigh = 1.0', "factors.vehicle.mass.high: must exceed low"),
    ('[design]\nkind = "sobol"', "design.kind: must be one of grid, random, lhs, zip"),
    # two factors on one value: the row would name one and the flight fly the other
    ('[factors."disturbances.wind.fans[0].speed_at_origin"]\nvalues = [1.0]\n'
     '[factors."disturbances.wind.fans.speed_at_origin"]\nvalues = [5.0]',
     "factors.disturbances.wind.fans.speed_at_origin: sets what "
     "factors.disturbances.wind.fans[0].speed_at_origin sets too"),
    ('[factors."controller.position_learning_rates[1]"]\nvalues = [0.05]\n'
     '[factors."controller.position_learning_rates"]\nvalues = [0.04]',
     "factors.controller.position_learning_rates: sets what "
     "factors.controller.position_learning_rates[1] sets too"),
    ('[factors."controller.position_learning_rates[1].x"]\nvalues = [0.05]',
     "factors.controller.position_learning_rates[1]: a number, with no key under it"),
    ('[factors."controller.mass.x"]\nvalues = [0.05]', "factors.controller.mass: a number, with no key under it"),
    ('[factors."controller.position_learning_rates.x"]\nvalues = [0.05]',
     "factors.controller.position_learning_rates: a list of numbers, with no key under it"),
])
def test_a_bad_campaign_is_one_line_naming_the_field(tmp_path, factor, expected):
    path = write(tmp_path, f'scenario = "case_III_wind.toml"\n{factor}\n', "bad.toml")
    out = run_cli("campaign", str(path), "--out", str(tmp_path / "out"), "--serial")
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: {path}: {expected}")
    assert not (tmp_path / "out" / "flights").exists()


@pytest.mark.slow
def test_campaign_command_writes_the_dataset_and_the_maps(tmp_path):
    path = write(tmp_path, SMALL)
    out = run_cli("campaign", str(path), "--out", str(tmp_path / "out"), "--serial", "--no-progress")
    assert out.returncode == 0, out.stderr
    rows = pd.read_parquet(tmp_path / "out" / "flights")  # the partitioned dataset as pyarrow reads it
    assert len(rows) == 8 and set(rows["controller"].astype(str)) == {"flc", "sl_flc"}
    figures = tmp_path / "out" / "figures"
    assert {p.name for p in figures.glob("*.png")} == {"map_flc.png", "map_sl_flc.png",
                                                       "improvement_sl_flc.png"}
    assert "Improvement over FLC" in (tmp_path / "out" / "report.html").read_text()
    again = run_cli("campaign", str(path), "--out", str(tmp_path / "out"), "--serial", "--no-progress")
    assert "0 flown" in again.stdout and "8 already done" in again.stdout
    manifest = json.loads((tmp_path / "out" / "campaign.json").read_text())
    assert manifest["flights"] == 8
