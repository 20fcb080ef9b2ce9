"""Fair baselines: every law tuned with the same budget on the vehicle it is compared on.

Each law of the cases is tuned by :mod:`slflc.experiments.tune` on each case and on each vehicle
model (idealised, calibrated) with the same budget: :data:`TRIALS` Optuna trials (TPE from the
same sampler seed, the first trial the scenario's own parameters), the same objective (the mean
Euclidean error over the case flown on :data:`TUNING_SEEDS`), its gains (k1_des and k2_des per
axis, x0.5 to x2) and its own keys (:data:`slflc.experiments.tune.LAW_SPACES`). A trial in which a
flight crashes or diverges scores nothing; a law with no trial that completes is reported as
failing on that vehicle, with the reason its trials gave.

The tuned [controller] keys, per vehicle model, case and law, are written to
``tuned_baselines.toml``; the copy shipped beside this module is what ``slflc reproduce`` flies
(its "seeds" section, on seeds 1-10, which the tuning never saw) beside the default gains.
Regenerate it with ``slflc baselines`` (about 10 min on two cores).
"""

from __future__ import annotations

import functools
import json
import sys
from importlib import resources
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from slflc.core.errors import InputError
from slflc.core.storage import write_text
from slflc.experiments import campaign as campaigns
from slflc.experiments import tune as tuning
from slflc.paper import case_studies
from slflc.scenario.files import parse_scenario, toml_value

#: Optuna trials per law, case and vehicle model: the same for every law
TRIALS = 40
#: the seeds the tuning flies (the report's statistics fly seeds 1-10: none of these)
TUNING_SEEDS = (101, 102, 103)
VEHICLE_MODELS = ("ideal", "calibrated")
SHIPPED = "tuned_baselines.toml"


def case_scenario(case: str, vehicle_model: str, seed: int | None = None):
    """The case on ``vehicle_model``, at ``seed`` (default: the case's own)."""
    data = case_studies.load_case(case).model_dump(exclude_unset=True)
    data["vehicle_model"] = vehicle_model
    if seed is not None:
        data["seed"] = seed
    return parse_scenario(data, case, law_checks=False)


def tuned_keys(setup: tuning.TuneSetup, params: dict) -> dict:
    """The [controller] keys a trial's parameters set: the law's own and its gains."""
    data = tuning.apply_params(setup.base, params, setup.gains, setup.law)
    keys = list(setup.space) + ["position_gains_desired", "velocity_gains_desired"]
    if setup.law in ("sl_flc", "pid_equivalent"):
        keys += ["position_gains_initial", "velocity_gains_initial"]
    return {k: [float(x) for x in data["controller"][k]] for k in keys}


def tune_one(case: str, model: str, law: str, out_dir: Path, trials: int, engine,
             progress: bool = False) -> dict:
    """One law tuned on one case and vehicle model: its entry of the result."""
    scenario = case_scenario(case, model, TUNING_SEEDS[0])
    setup = tuning.make_setup(scenario, seeds=len(TUNING_SEEDS), gains=True, law=law)
    try:
        study = tuning.run_tune(setup, out_dir, trials, None, engine, 0, progress)
    except InputError as exc:  # no trial completed: the reason the first trial gave
        import optuna

        study = optuna.load_study(study_name=tuning.study_name(setup),
                                  storage=f"sqlite:///{out_dir / 'study.db'}")
        reasons = [t.user_attrs.get("failed") or t.user_attrs.get("refused") for t in study.trials]
        return {"completed_trials": 0, "failing": next((r for r in reasons if r), str(exc))}
    summary = json.loads((out_dir / "tune.json").read_text())
    best = summary["best"]
    paper = summary["paper"]
    return {"completed_trials": summary["completed"], "trials": summary["trials"],
            "objective_m": best["values"][0],
            "default_objective_m": paper["values"][0] if paper and paper["values"] else None,
            "controller": tuned_keys(setup, best["params"]), "study": study.study_name}


def tune_baselines(out_dir: Path, trials: int = TRIALS, laws=None, cases=None,
                   vehicle_models=VEHICLE_MODELS, workers: int | None = None,
                   progress: bool = True) -> dict:
    """Tune every law on every case and vehicle model (see the module's notes); write
    DIR/tuned_baselines.toml and DIR/baselines.json, each study under DIR/MODEL/CASE/LAW/.
    Returns model -> case -> law -> entry."""
    from tqdm import tqdm

    out_dir = Path(out_dir)
    cases = list(cases or case_studies.CASES)
    result: dict = {}
    jobs = [(m, c, law) for m in vehicle_models for c in cases
            for law in (laws or case_studies.load_case(c).controllers)]
    with campaigns.Engine(None if workers != 1 else "serial", workers) as engine, tqdm(
            total=len(jobs), desc="slflc baselines", unit="study", disable=not progress) as bar:
        for model, case, law in jobs:
            entry = tune_one(case, model, law, out_dir / model / case / law, trials, engine)
            result.setdefault(model, {}).setdefault(case, {})[law] = entry
            bar.update()
            write_text(out_dir / "baselines.json", json.dumps(result, indent=2))
    write_text(out_dir / SHIPPED, baselines_toml(result, trials))
    return result


def baselines_toml(result: dict, trials: int) -> str:
    """The tuned keys as TOML: a [MODEL.CASE.LAW] table of [controller] keys each; a law that
    could not be made to fly has ``failing`` instead."""
    lines = [f"# Every law tuned by `slflc baselines` with the same budget: {trials} Optuna trials "
             f"on seeds {', '.join(map(str, TUNING_SEEDS))}",
             "# (objective: the mean Euclidean error), per vehicle model, case and law. Each "
             "table holds the law's [controller] keys."]
    for model, by_case in result.items():
        for case, by_law in by_case.items():
            for law, entry in by_law.items():
                lines.append(f"\n[{model}.{case}.{law}]")
                if "failing" in entry:
                    lines.append(f"failing = {toml_value(entry['failing'])}")
                    continue
                lines.append(f"objective_m = {toml_value(round(entry['objective_m'], 6))}")
                lines.extend(f"{k} = {toml_value([round(x, 6) for x in v])}"
                             for k, v in entry["controller"].items())
    return "\n".join(lines) + "\n"


@functools.lru_cache(maxsize=1)
def shipped() -> dict:
    """The shipped tuned keys: model -> case -> law -> table ({} where none are shipped)."""
    path = resources.files("slflc.paper") / SHIPPED
    if not path.is_file():
        return {}
    return tomllib.loads(path.read_text())


def tuned_controller(case: str, model: str, law: str) -> dict | None:
    """The shipped [controller] keys of ``law`` tuned on ``case`` and ``model``; None when none
    are shipped or the law could not be made to fly there."""
    entry = shipped().get(model, {}).get(case, {}).get(law)
    if entry is None or "failing" in entry:
        return None
    return {k: v for k, v in entry.items() if k != "objective_m"}


def keeps_defaults(case: str, model: str, law: str) -> bool:
    """Whether ``law``'s tuned keys on ``case`` and ``model`` are its default ones: no trial of
    the tuning beat the first, the defaults."""
    import numpy as np

    tuned = tuned_controller(case, model, law)
    if tuned is None:
        return False
    default = case_studies.load_case(case).controller
    for key, value in tuned.items():
        given = getattr(default, key)
        if given is None or np.shape(given) != np.shape(value) or \
                not np.allclose(np.asarray(value, float), np.asarray(given, float), rtol=1e-5, atol=1e-9):
            return False
    return True
