"""slflc tune: a small study in SQLite is no worse than the scenario's own parameters on its
objective, resumes from its storage, refuses unstable trials before flying, and its best.toml
loads and flies to the value the study recorded."""

import subprocess
import sys

import optuna
import pytest

from slflc.experiments import campaign as campaigns, campaign_flight
from slflc.experiments import tune as tuning
from slflc.scenario.files import load_scenario
from slflc.paper.case_studies import scenario_path

CASE_III = str(scenario_path("case_III"))


@pytest.fixture
def setup():
    return tuning.make_setup(load_scenario(CASE_III), seeds=2, duration=5.0)


def objective_of(setup, params):
    with campaigns.Engine("serial") as engine:
        values, rows, why = tuning.evaluate(setup, params, engine)
    assert why is None, why
    return values[0]


@pytest.mark.slow
def test_a_small_study_is_no_worse_than_the_paper_resumes_and_writes_a_loadable_best(tmp_path, setup):
    with campaigns.Engine("serial") as engine:
        study = tuning.run_tune(setup, tmp_path, trials=5, engine=engine, progress=False)
    assert (tmp_path / "study.db").is_file()
    first = [(t.number, t.params, t.state) for t in study.trials]
    assert len(first) == 5

    # the paper's parameters, flown independently of the study, against the study's best
    paper = objective_of(setup, tuning.paper_params(setup))
    assert study.trials[0].user_attrs["paper"] and study.trials[0].value == paper
    assert study.best_value <= paper

    # best.toml is a scenario that loads (with the stability check) and flies to the best value
    best = load_scenario(tmp_path / "best.toml")
    for key in tuning.RATE_RANGES:
        assert list(getattr(best.controller, key)) == [study.best_params[f"{key}[{i}]"] for i in range(3)]
    assert best.duration == load_scenario(CASE_III).duration  # the scenario's, not the objective's
    again = tuning.make_setup(best, seeds=2, duration=5.0)
    assert objective_of(again, tuning.paper_params(again)) == study.best_value

    # resume: the same arguments load the same study and add trials up to the new total
    with campaigns.Engine("serial") as engine:
        resumed = tuning.run_tune(setup, tmp_path, trials=7, engine=engine, progress=False)
    assert resumed.study_name == study.study_name
    assert len(resumed.trials) == 7
    assert [(t.number, t.params, t.state) for t in resumed.trials[:5]] == first
    assert resumed.best_value <= study.best_value


def test_an_unstable_trial_is_refused_before_any_flight(tmp_path, setup, monkeypatch):
    flown = []
    real_fly_batch = campaign_flight.fly_batch
    monkeypatch.setattr(campaign_flight, "fly_batch",
                        lambda b, s=None: flown.extend(b) or real_fly_batch(b, s))
    unstable = {**tuning.paper_params(setup), **{f"disturbance_learning_rates[{i}]": 20.0 for i in range(3)}}
    study = optuna.create_study(storage=f"sqlite:///{tmp_path / 'study.db'}",
                                study_name=tuning.study_name(setup))
    study.enqueue_trial(tuning.paper_params(setup), user_attrs={"paper": True})
    study.enqueue_trial(unstable)
    with campaigns.Engine("serial") as engine:
        study = tuning.run_tune(setup, tmp_path, trials=2, engine=engine, progress=False)
    refused = study.trials[1]
    assert refused.state == optuna.trial.TrialState.PRUNED
    assert "sampled loop is unstable" in refused.user_attrs["refused"]
    assert len(flown) == 2  # the paper's two flights; none for the refused trial


@pytest.mark.slow
def test_tune_command_two_objectives(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "slflc.cli", "tune", CASE_III, "--trials", "3", "--out",
         str(tmp_path), "--serial", "--seeds", "1", "--duration", "5", "--second", "tilt",
         "--no-progress"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "max_tilt_cmd_deg" in out.stdout
    assert {p.name for p in (tmp_path / "figures").glob("*.png")} >= {"history.png", "pareto.png"}
    load_scenario(tmp_path / "best.toml")


def test_a_bad_storage_url_is_one_line(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "slflc.cli", "tune", CASE_III, "--trials", "1", "--out",
         str(tmp_path), "--serial", "--storage", "no-such-scheme"], capture_output=True,
        text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.startswith("error: --storage: no-such-scheme: ") and out.stderr.count("\n") == 1


@pytest.mark.slow
def test_a_resumed_tune_flies_the_killed_trials_parameters_and_repeats_no_earlier_trial(tmp_path, setup):
    import socket

    with campaigns.Engine("serial") as engine:
        study = tuning.run_tune(setup, tmp_path, trials=2, engine=engine, progress=False)
    # the trial a killed process was flying: RUNNING in the storage, its owner's pid gone
    ended = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                           capture_output=True, text=True, check=True)
    killed = study.ask()
    params = tuning._suggest(killed, setup)
    killed.set_user_attr("owner", f"{socket.gethostname()}:{int(ended.stdout)}")
    with campaigns.Engine("serial") as engine:
        resumed = tuning.run_tune(setup, tmp_path, trials=4, engine=engine, progress=False)
    assert resumed.trials[killed.number].state == optuna.trial.TrialState.FAIL
    retry = [t for t in resumed.trials if t.user_attrs.get("retry_of") == killed.number]
    assert len(retry) == 1 and retry[0].params == params
    finished = [t for t in resumed.trials
                if t.state in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)]
    assert len(finished) == 4 and retry[0] in finished
    points = [tuple(sorted(t.params.items())) for t in finished]
    assert len(set(points)) == len(points)  # the resumed sampler drew no earlier point again


# ---- any law, not only SL-FLC -----------------------------------------------------------------

def test_every_law_has_a_space_of_its_own_keys_that_the_scenario_declares():
    from slflc.scenario.schema import LAWS, Scenario

    assert set(tuning.LAW_SPACES) == set(LAWS)
    controller = Scenario().model_dump()["controller"]
    for law, space in tuning.LAW_SPACES.items():
        for key, (low, high) in space.items():
            assert key in controller, (law, key)
            assert 0 < low < high


def test_a_baseline_is_tuned_by_its_own_keys_and_flies_as_itself():
    """DOB-FLC's trial sets its observer bandwidth (not SL-FLC's rates) and flies DOB-FLC: a
    lower bandwidth changes the flight; FLC, which has no keys of its own, is tuned by its gains."""
    setup = tuning.make_setup(load_scenario(CASE_III), seeds=1, duration=5.0, law="dob_flc")
    params = tuning.paper_params(setup)
    assert set(params) == {f"observer_gains[{i}]" for i in range(3)}
    assert params["observer_gains[0]"] == 2.0  # the scenario's own
    data = tuning.apply_params(setup.flights[0], {**params, "observer_gains[0]": 0.3}, False, "dob_flc")
    assert data["controllers"] == ["dob_flc"]
    assert data["controller"]["observer_gains"][0] == 0.3
    assert objective_of(setup, params) != objective_of(setup, {**params, "observer_gains[0]": 0.3})
    flc = tuning.make_setup(load_scenario(CASE_III), seeds=1, duration=5.0, law="flc")
    assert flc.gains and set(tuning.paper_params(flc)) == {"gain_scale_x", "gain_scale_y", "gain_scale_z"}
    assert tuning.study_name(flc) != tuning.study_name(setup)


def test_flc_i_beyond_its_routh_bound_is_refused_before_flying():
    setup = tuning.make_setup(load_scenario(CASE_III), seeds=1, duration=5.0, law="flc_i")
    params = tuning.paper_params(setup)
    assert params["integral_gains[2]"] == pytest.approx(0.1 * 8.0 * 3.8)  # the unset default
    with campaigns.Engine("serial") as engine:
        values, rows, why = tuning.evaluate(setup, {**params, "integral_gains[2]": 40.0}, engine)  # > 8 * 3.8
    assert values is None and rows == [] and why.startswith("refused:") and "integral_gains" in why


def test_an_unknown_law_is_one_line():
    from slflc.core.errors import InputError

    with pytest.raises(InputError, match="--controller: must be one of"):
        tuning.make_setup(load_scenario(CASE_III), law="pid")
