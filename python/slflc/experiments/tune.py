"""``slflc tune``: a law's own parameters (SL-FLC's learning rates, DOB-FLC's observer bandwidth, ...,
:data:`LAW_SPACES`) and optionally its gains, per axis, tuned with Optuna.

The objective of a trial is the mean, over a small campaign of flights (the scenario at several
seeds, or the flights of a campaign file), of each flight's mean Euclidean error; with
``second`` it is two objectives, that error and the mean peak commanded tilt (``tilt``) or the
RMS virtual control (``effort``). A trial whose SL-FLC the core's sampled-loop stability check
refuses (:func:`slflc.scenario.stability.sampled_refusal`) is pruned before any flight, with the reason in
its ``refused`` attribute; so is a trial in which a flight crashes or diverges. The first trial
of a new study is the scenario's own parameters (the paper's), so the best is never worse than
them on this objective.

The study lives in ``sqlite:///DIR/study.db`` unless ``storage`` names another Optuna RDB URL
(PostgreSQL for several machines); its name carries a digest of the objective, so a rerun with
the same arguments resumes it and one with other arguments starts another.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slflc.core.errors import InputError
from slflc.core.laws import LAWS
from slflc.experiments import campaign_flight, campaign_spec
from slflc.scenario.schema import ScenarioError
from slflc.scenario.files import parse_scenario, scenario_toml
from slflc.report.plots import save_fitted
from slflc.core.storage import replacing, write_text

AXES = ("x", "y", "z")
LAW = "sl_flc"
#: SL-FLC's searched ranges (log-uniform): wide enough to cross the sampled loop's stability boundary
RATE_RANGES = {
    "position_learning_rates": (1e-3, 2.0),
    "velocity_learning_rates": (1e-3, 2.0),
    "disturbance_learning_rates": (1e-2, 20.0),
}
#: each law's own scenario keys that tune searches, per axis (log-uniform ranges), declared once;
#: every law also has its gains, k1_des and k2_des, with ``gains``. The ranges reach well below
#: and above each key's default. FLC-I's k_int above its Routh bound k1 k2 (eq. 9) is refused
#: before flying, as SL-FLC's learning rates beyond the sampled loop's boundary are.
LAW_SPACES = {
    "flc": {},
    "flc_i": {"integral_gains": (0.1, 30.0)},
    "sl_flc": RATE_RANGES,
    "dob_flc": {"observer_gains": (0.05, 20.0)},
    "pid_equivalent": RATE_RANGES,  # its parameters are SL-FLC's keys, frozen (eq. 29)
    "l1": {"l1_filter_bandwidth": (0.05, 20.0), "l1_predictor_pole": (0.1, 20.0)},
    "indi": {"indi_filter_bandwidth": (2.0, 100.0), "indi_actuator_time_constant": (0.02, 0.5)},
}
GAIN_SCALE = (0.5, 2.0)  # --gains: k1_des, k2_des times this (k(0) keeps its ratio to k_des)
SECOND_OBJECTIVES = {"tilt": "max_tilt_cmd_deg", "effort": "rms_virtual_control_m_s2"}


@dataclass
class TuneSetup:
    """What one trial flies: the base scenario (a model_dump), the objective's flights (scenario
    dumps, without the trial's parameters) and the objective's options."""

    base: dict
    flights: list[dict]
    gains: bool = False
    second: str | None = None
    law: str = LAW

    @property
    def space(self) -> dict:
        """The law's searched keys and ranges (:data:`LAW_SPACES`; none: its gains only)."""
        return LAW_SPACES.get(self.law, {})

    def digest(self) -> str:
        blob = json.dumps({"flights": self.flights, "gains": self.gains, "second": self.second,
                           "ranges": self.space, "gain_scale": GAIN_SCALE,
                           **({"law": self.law} if self.law != LAW else {})}, sort_keys=True,
                          default=list)
        return hashlib.sha256(blob.encode()).hexdigest()[:10]


def make_setup(scenario, seeds: int = 3, duration: float | None = None, campaign=None,
               gains: bool = False, second: str | None = None, law: str = LAW) -> TuneSetup:
    """The objective's flights: the scenario at ``seeds`` seeds from its own, or (``campaign``,
    a :class:`slflc.experiments.campaign_spec.Campaign`) the design points of a campaign, each flown by
    ``law`` (a law with no keys of its own, FLC, is tuned by its gains: ``gains`` is implied)."""
    base = scenario.model_dump(mode="json")  # best.toml is this with the best parameters
    if second is not None and second not in SECOND_OBJECTIVES:
        raise InputError(f"--second: must be one of {', '.join(SECOND_OBJECTIVES)} (got {second!r})")
    if law not in LAWS:
        raise InputError(f"--controller: must be one of {', '.join(LAWS)} (got {law!r})")
    gains = gains or not LAW_SPACES.get(law)
    if campaign is not None:
        tuned = {f"controller.{k}" for k in LAW_SPACES.get(law, {})}
        if gains:
            tuned |= {"controller.position_gains_desired", "controller.velocity_gains_desired",
                      "controller.position_gains_initial", "controller.velocity_gains_initial"}
        clash = sorted({f.path for f in campaign.factors if f.path.split("[")[0] in tuned})
        if clash:
            raise InputError(f"--campaign: {campaign.source}: factors.{clash[0]} varies a key "
                             "that slflc tune tunes; leave it out of the campaign")
        if campaign.base.get("name") != base.get("name"):
            raise InputError(f"--campaign: {campaign.source}: flies scenario "
                             f"{campaign.base.get('name')!r}, not SCENARIO's {base.get('name')!r}; "
                             "tune the campaign's own scenario")
        flights = []
        for f in campaign_spec.expand(campaign):
            if f.law == campaign.controllers[0]:
                data = copy.deepcopy(f.scenario)
                if duration is not None:
                    data["duration"] = duration
                flights.append(data)
    else:
        flights = []
        for i in range(seeds):
            data = copy.deepcopy(base)
            data["seed"] = base["seed"] + i
            if duration is not None:
                data["duration"] = duration
            flights.append(data)
    return TuneSetup(base, flights, gains, second, law)


def paper_params(setup: TuneSetup) -> dict:
    """The base scenario's own parameters, in the study's names (an unset FLC-I k_int: its
    default, 10 % of k1 k2; a default outside the searched range: the range's nearest end)."""
    c = setup.base["controller"]
    params = {}
    for key, (low, high) in setup.space.items():
        for i in range(3):
            value = c[key][i] if c[key] is not None else None
            if value is None and key == "integral_gains":
                value = 0.1 * c["position_gains_desired"][i] * c["velocity_gains_desired"][i]
            params[f"{key}[{i}]"] = min(high, max(low, float(value)))
    if setup.gains:
        params.update({f"gain_scale_{axis}": 1.0 for axis in AXES})
    return params


def apply_params(data: dict, params: dict, gains: bool, law: str = LAW) -> dict:
    """A scenario dump with a trial's parameters set, flown by ``law`` (a new dict)."""
    data = copy.deepcopy(data)
    c = data["controller"]
    for key in LAW_SPACES.get(law, {}):
        c[key] = [float(params[f"{key}[{i}]"]) for i in range(3)]
    if gains:
        for i, axis in enumerate(AXES):
            s = float(params[f"gain_scale_{axis}"])
            for desired, initial in (("position_gains_desired", "position_gains_initial"),
                                     ("velocity_gains_desired", "velocity_gains_initial")):
                ratio = c[initial][i] / c[desired][i]
                c[desired] = [*c[desired][:i], c[desired][i] * s, *c[desired][i + 1:]]
                c[initial] = [*c[initial][:i], c[desired][i] * ratio, *c[initial][i + 1:]]
    data["controllers"] = [law]
    return data


def refusal(data: dict) -> str | None:
    """Why the core (or, for SL-FLC, its sampled-loop stability check) would not fly ``data``'s
    controllers."""
    try:
        parse_scenario(data, "trial")
    except ScenarioError as exc:
        return str(exc).split(": ", 1)[1]
    return None


def evaluate(setup: TuneSetup, params: dict, engine) -> tuple[list[float] | None, list[dict], str | None]:
    """Fly the objective's flights with ``params``: (objective values or None, rows, why not).

    None with a reason when the stability check refuses the parameters (nothing flies) or a
    flight did not complete."""
    first = apply_params(setup.flights[0], params, setup.gains, setup.law)
    reason = refusal(first)
    if reason is not None:
        return None, [], f"refused: {reason}"
    specs = []
    for i, data in enumerate(setup.flights):
        data = apply_params(data, params, setup.gains, setup.law)
        specs.append(campaign_spec.Flight(i, setup.law, {}, data,
                                      campaign_spec.flight_hash(data, setup.law, False)))
    rows = sorted((r for batch in engine.map(campaign_flight.fly_batch,
                                             campaign_flight.batches(specs, engine.n_workers))
                   for r in batch), key=lambda r: r["index"])
    bad = [r for r in rows if r["exit_code"] != 0]
    if bad:
        return None, rows, bad[0]["exit_status"]
    values = [float(np.mean([r["mean_euclidean_error_m"] for r in rows]))]
    if setup.second:
        values.append(float(np.mean([r[SECOND_OBJECTIVES[setup.second]] for r in rows])))
    return values, rows, None


def study_name(setup: TuneSetup) -> str:
    law = "" if setup.law == LAW else f"{setup.law}-"
    return f"slflc-tune-{law}{setup.base['name']}-{setup.digest()}"


def _suggest(trial, setup: TuneSetup) -> dict:
    params = {}
    for key, (low, high) in setup.space.items():
        for i in range(3):
            params[f"{key}[{i}]"] = trial.suggest_float(f"{key}[{i}]", low, high, log=True)
    if setup.gains:
        for axis in AXES:
            params[f"gain_scale_{axis}"] = trial.suggest_float(f"gain_scale_{axis}", *GAIN_SCALE, log=True)
    return params


def _stale_trial_retry() -> dict:
    """RDBStorage's argument for Optuna's callback that enqueues a heartbeat-stale trial's
    parameters once more (named heartbeat_stale_trial_callback since Optuna 4.9)."""
    import inspect

    import optuna

    if "heartbeat_stale_trial_callback" in inspect.signature(optuna.storages.RDBStorage).parameters:
        return {"heartbeat_stale_trial_callback":
                optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)}
    return {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}


def open_study(storage: str, name: str, directions: list[str], sampler):
    """Create or load the Optuna study ``name`` in ``storage`` (any RDB URL Optuna accepts); a
    URL that does not parse, a driver that is missing, a database that cannot be reached or is
    not Optuna's is an InputError naming ``--storage``."""
    import optuna

    try:
        # a heartbeat, so that the trial of a process that was killed is marked failed by the
        # next process on the same storage instead of staying RUNNING
        import warnings

        with warnings.catch_warnings():  # the heartbeat is "experimental" in Optuna 3-5
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            rdb = optuna.storages.RDBStorage(
                storage, heartbeat_interval=30, grace_period=90,
                # and its parameters flown again (a killed trial of this machine: retry_killed_trials)
                **_stale_trial_retry())
        return optuna.create_study(storage=rdb, study_name=name, load_if_exists=True,
                                   directions=directions, sampler=sampler)
    except (ImportError, ValueError, optuna.exceptions.OptunaError) as exc:
        raise InputError(f"--storage: {storage}: {' '.join(str(exc).split())}") from None
    except Exception as exc:  # a driver's error: cannot connect, bad database
        if type(exc).__module__.startswith(("sqlalchemy", "psycopg", "sqlite3")):
            raise InputError(f"--storage: {storage}: {' '.join(str(exc).split())[:200]}") from None
        raise


def run_tune(setup: TuneSetup, out_dir: Path, trials: int, storage: str | None = None,
             engine=None, sampler_seed: int = 0, progress: bool = True):
    """Run (or resume) the study until it holds ``trials`` finished trials; write DIR/best.toml,
    DIR/trials.csv, DIR/tune.json and the figures. Returns the study."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{out_dir / 'study.db'}"
    directions = ["minimize"] * (2 if setup.second else 1)
    study = open_study(storage, study_name(setup), directions,
                       optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=8))
    retry_killed_trials(study)
    # a resumed study goes on from where it is: the sampler's seed moves with the trials it
    # holds, so that a rerun does not draw the first run's points again (deterministic still)
    study.sampler = optuna.samplers.TPESampler(seed=sampler_seed + len(study.trials),
                                               n_startup_trials=8)
    if not any(t.user_attrs.get("paper") for t in study.trials):  # once, even when shared
        study.set_user_attr("objective", {"flights": len(setup.flights), "gains": setup.gains,
                                          "second": setup.second, "law": setup.law})
        study.enqueue_trial(paper_params(setup), user_attrs={"paper": True})

    def objective(trial):
        trial.set_user_attr("owner", _owner())
        params = _suggest(trial, setup)
        values, rows, why = evaluate(setup, params, engine)
        if values is None:
            trial.set_user_attr("refused" if why.startswith("refused") else "failed", why)
            raise optuna.TrialPruned(why)
        trial.set_user_attr("flights", len(rows))
        return values if setup.second else values[0]

    # a FAIL is a trial whose process was killed (its parameters are flown again, above): it
    # is not one of the finished trials asked for
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    finished = len(study.get_trials(deepcopy=False, states=states))
    if finished < trials:
        callback = optuna.study.MaxTrialsCallback(trials, states=states)
        study.optimize(objective, n_trials=trials - finished, callbacks=[callback],
                       show_progress_bar=progress, catch=())
    write_results(study, setup, out_dir)
    return study


def _owner() -> str:
    import socket

    return f"{socket.gethostname()}:{os.getpid()}"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def retry_killed_trials(study) -> list[int]:
    """Trials left RUNNING by a process of this machine that is gone (killed): each is marked
    failed and its parameters are enqueued again, so that a resumed study flies them instead of
    dropping them. (A trial of another machine's process is left to Optuna's heartbeat.)
    Returns the numbers of the trials retried."""
    import optuna

    host = _owner().rsplit(":", 1)[0]
    retried = []
    for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
        owner = trial.user_attrs.get("owner", "")
        where, _, pid = owner.rpartition(":")
        if where != host or not pid.isdigit() or _alive(int(pid)):
            continue
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
        attrs = {"retry_of": trial.number, **({"paper": True} if trial.user_attrs.get("paper") else {})}
        study.enqueue_trial(trial.params, user_attrs=attrs)
        retried.append(trial.number)
    return retried


def best_trial(study):
    """The single objective's best, or the Pareto front's trial of lowest error."""
    if len(study.directions) == 1:
        return study.best_trial
    return min(study.best_trials, key=lambda t: t.values[0])


def write_results(study, setup: TuneSetup, out_dir: Path) -> None:
    import optuna

    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if not complete:
        raise InputError("tune: no trial completed (every one was refused or failed); widen the "
                         "scenario's stability margin or lower its learning rates")
    best = best_trial(study)
    params = {k: best.params[k] for k in paper_params(setup)}
    data = apply_params(setup.base, params, setup.gains, setup.law)
    data["controllers"] = setup.base["controllers"]
    data["name"] = f"{setup.base['name']}_tuned"
    data["description"] = (f"{setup.base['name']} with {setup.law}'s parameters tuned by slflc "
                           f"tune (trial {best.number} of study {study.study_name})")
    write_text(out_dir / "best.toml", scenario_toml(data))
    paper = next((t for t in study.trials if t.user_attrs.get("paper")
                  and t.state != optuna.trial.TrialState.FAIL), None)
    summary = {
        "study": study.study_name, "trials": len(study.trials),
        "completed": len(complete),
        "refused": sum("refused" in t.user_attrs for t in study.trials),
        "failed": sum("failed" in t.user_attrs for t in study.trials),
        "best": {"trial": best.number, "values": best.values, "params": params},
        "paper": None if paper is None else {"trial": paper.number, "values": paper.values,
                                             "params": paper.params, "state": paper.state.name},
        "objectives": ["mean_euclidean_error_m"]
                      + ([SECOND_OBJECTIVES[setup.second]] if setup.second else []),
        "flights_per_trial": len(setup.flights),
        "law": setup.law,
    }
    write_text(out_dir / "tune.json", json.dumps(summary, indent=2))
    with replacing(out_dir / "trials.csv") as tmp:
        study.trials_dataframe().to_csv(tmp, index=False)
    plot_study(study, out_dir / "figures", setup)


def plot_study(study, figures: Path, setup: TuneSetup) -> None:
    """The optimisation history, the Pareto front (two objectives) and the parameter
    importances, as PNGs under ``figures``."""
    import matplotlib

    matplotlib.use("Agg")
    import optuna

    figures.mkdir(parents=True, exist_ok=True)
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    _plot_history(study, complete, figures)
    if setup.second:
        _plot_pareto(study, complete, figures, setup.second)
    if len(complete) >= 2:
        _plot_importances(study, figures)


def _plot_history(study, complete, figures: Path) -> None:
    import matplotlib.pyplot as plt

    numbers = [t.number for t in complete]
    errors = [t.values[0] for t in complete]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(numbers, errors, "o", ms=4, label="trial")
    ax.plot(numbers, np.minimum.accumulate(errors), "-", label="best so far")
    refused = [t.number for t in study.trials if "refused" in t.user_attrs]
    if refused:
        ax.plot(refused, [max(errors)] * len(refused), "x", color="red",
                label="refused (unstable), not flown")
    paper = [t for t in complete if t.user_attrs.get("paper")]
    if paper:
        ax.axhline(paper[0].values[0], color="grey", ls="--", lw=1, label="the scenario's parameters")
    ax.set_xlabel("trial")
    ax.set_ylabel("mean Euclidean error (m)")
    ax.set_title("Optimisation history", fontsize=10)
    ax.legend(loc="best", fontsize=7)
    save_fitted(fig, figures / "history.png", dpi=110)
    plt.close(fig)


def _plot_pareto(study, complete, figures: Path, second: str) -> None:
    import matplotlib.pyplot as plt

    front = {t.number for t in study.best_trials}
    fig, ax = plt.subplots(figsize=(5, 4))
    ax.plot([t.values[0] for t in complete], [t.values[1] for t in complete], "o", ms=4,
            color="lightgrey", label="trial")
    pts = sorted((t.values for t in complete if t.number in front))
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", ms=5, label="Pareto front")
    ax.set_xlabel("mean Euclidean error (m)")
    ax.set_ylabel(SECOND_OBJECTIVES[second])
    ax.set_title("Pareto front", fontsize=10)
    ax.legend(loc="best", fontsize=7)
    save_fitted(fig, figures / "pareto.png", dpi=110)
    plt.close(fig)


def _plot_importances(study, figures: Path) -> None:
    import warnings

    import matplotlib.pyplot as plt
    import optuna

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # PED-ANOVA's note that low values are wanted
            importances = optuna.importance.get_param_importances(
                study, target=lambda t: t.values[0],
                evaluator=optuna.importance.PedAnovaImportanceEvaluator())
    except (RuntimeError, ValueError, ImportError):
        importances = {}
    if importances:
        names = list(importances)[::-1]
        fig, ax = plt.subplots(figsize=(6, 0.3 * len(names) + 1.2))
        ax.barh(names, [importances[n] for n in names])
        ax.set_xlabel("importance for the mean Euclidean error (PED-ANOVA)")
        ax.set_title("Parameter importances", fontsize=10)
        save_fitted(fig, figures / "importances.png", dpi=110)
        plt.close(fig)
