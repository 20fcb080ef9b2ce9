"""Fair baselines (slflc baselines): every law tuned with the same budget on each vehicle, the
tuned keys shipped and flown by reproduce's seed study beside the default ones; and the
calibration's noise keys bounded by real flights."""

import sys

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from slflc.paper import baselines, calibration, case_studies, seeds


def test_one_law_tuned_on_one_case_writes_its_keys_and_the_same_budget(tmp_path):
    result = baselines.tune_baselines(tmp_path, trials=2, laws=["dob_flc"], cases=["case_I"],
                                      vehicle_models=("ideal",), workers=1, progress=False)
    entry = result["ideal"]["case_I"]["dob_flc"]
    assert entry["trials"] == 2 and entry["completed_trials"] >= 1
    # the first trial is the scenario's own: the tuned objective is never worse than it
    assert entry["objective_m"] <= entry["default_objective_m"]
    shipped = tomllib.loads((tmp_path / baselines.SHIPPED).read_text())
    table = shipped["ideal"]["case_I"]["dob_flc"]
    assert set(table) == {"objective_m", "observer_gains", "position_gains_desired",
                          "velocity_gains_desired"}
    assert "2 Optuna trials" in (tmp_path / baselines.SHIPPED).read_text()


def test_a_law_that_never_flies_is_written_as_failing_with_its_reason():
    text = baselines.baselines_toml({"calibrated": {"case_I": {"l1": {
        "completed_trials": 0, "failing": "diverged: tilted past 80 deg"}}}}, 40)
    table = tomllib.loads(text)["calibrated"]["case_I"]["l1"]
    assert table == {"failing": "diverged: tilted past 80 deg"}


def test_the_seed_study_flies_the_tuned_keys_where_shipped(monkeypatch):
    tuned = {"ideal": {"case_I": {"dob_flc": {"objective_m": 0.01, "observer_gains": [0.5, 0.6, 0.7]},
                                  "l1": {"failing": "crashed"}}}}
    monkeypatch.setattr(baselines, "shipped", lambda: tuned)
    s = seeds.scenario("case_I", "ideal", "dob_flc", "tuned")
    assert tuple(s.controller.observer_gains) == (0.5, 0.6, 0.7) and s.controllers == ["dob_flc"]
    assert tuple(seeds.scenario("case_I", "ideal").controller.observer_gains) == (2.0, 2.0, 2.0)
    jobs = seeds.jobs(["dob_flc", "l1"])
    tuned_jobs = {(c, m, law) for c, m, law, _, gains, _ in jobs if gains == "tuned"}
    assert tuned_jobs == {("case_I", "ideal", "dob_flc")}  # not L1 (failing), nor elsewhere
    assert len([j for j in jobs if j[4] == "default"]) == 2 * 3 * 2 * len(seeds.SEEDS)


def test_real_flights_cap_the_calibrations_noise_search():
    ranges = calibration.search_ranges({"gyro_vibration": (0.24, "a.BIN"), "velocity_noise": (0.5, "b")})
    assert ranges["gyro_vibration"][:2] == (0.0, 0.24)
    assert ranges["velocity_noise"][:2] == calibration.FITTED["velocity_noise"][:2]  # above: no cap
    assert ranges["setpoint_delay"] == calibration.FITTED["setpoint_delay"]
    result = calibration.Calibration({"gyro_vibration": 0.1}, 0.1, {}, {}, 1, (1, 2),
                                     real_bounds={"gyro_vibration": (0.24, "/x/a.BIN")})
    provenance = tomllib.loads(result.toml())["provenance"]
    assert provenance["bounded_by_real_flights"] == {"gyro_vibration": [0.24, "a.BIN"]}
    assert "gyro_vibration" in provenance["fitted_to_the_paper"]


def test_the_calibration_prunes_a_vehicle_on_which_the_papers_sl_flc_would_be_refused():
    """The paper flew SL-FLC in every case: a vehicle whose set-point delay puts the paper's
    learning rates past the sampled loop's boundary is not the paper's vehicle."""
    assert calibration.refusal_of_the_papers_sl_flc({}) is None
    why = calibration.refusal_of_the_papers_sl_flc({"setpoint_delay": 0.15, "attitude_time_constant": 0.2})
    assert why is not None and "sl_flc" in why


def test_tuned_keys_that_are_the_defaults_are_named_so(monkeypatch):
    default = case_studies.load_case("case_I").controller
    tuned = {"ideal": {"case_I": {
        "dob_flc": {"objective_m": 0.01, "observer_gains": list(default.observer_gains)},
        "l1": {"objective_m": 0.01, "observer_gains": [0.5, 0.6, 0.7]}}}}
    monkeypatch.setattr(baselines, "shipped", lambda: tuned)
    assert baselines.keeps_defaults("case_I", "ideal", "dob_flc")
    assert not baselines.keeps_defaults("case_I", "ideal", "l1")
    assert not baselines.keeps_defaults("case_I", "ideal", "indi")  # none shipped
