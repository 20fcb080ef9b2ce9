"""``slflc calibrate``: fit the unmodelled dynamics so that the simulated FLC flies as the paper's.

The paper's vehicle differs from the idealised simulation in ways the paper names or implies (an
offboard path through ROS and MAVROS, a Pixhawk attitude loop, frame vibration, a battery). The
[unmodelled] section models them (``slflc/sim/unmodelled.hpp``); this module fits some of its
keys with Optuna so that **FLC** in the three cases matches the paper's FLC numbers (mean
Euclidean and mean |z| error, where the paper gives them), averaged over seeds. The fit never
flies SL-FLC: the SL-FLC, FLC-I and DOB-FLC rows that ``slflc reproduce`` then flies on the
calibrated vehicle are predictions.

The objective is the mean of the squared log ratios sim / paper over the paper's FLC figures, so
that a factor of two too large and too small cost the same.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from slflc.sim import flight
from slflc.core.errors import InputError
from slflc.scenario.files import parse_scenario
from slflc.paper import case_studies
from slflc.experiments.tune import open_study
from slflc.report.plots import fit_texts
from slflc.core.storage import save_figure, write_text

#: The keys fitted and their search ranges (within the declared ones); log: searched in log scale.
FITTED = {
    "setpoint_delay": (0.0, 0.08, False),
    "attitude_time_constant": (0.0, 0.25, False),
    "level_wander": (0.0, 0.06, False),
    "level_wander_time": (0.5, 20.0, True),
    "velocity_noise": (0.0, 0.08, False),
    "gyro_vibration": (0.0, 1.0, False),
    "thrust_loss_per_minute": (0.0, 0.05, False),
}
#: The paper's FLC figures the fit matches: (case, metric) -> value.
TARGETS = {(case, metric): value
           for case, row in case_studies.PAPER.items()
           for metric, value in zip(("mean_euclidean_error_m", "mean_abs_z_error_m"), row["flc"])
           if value is not None}
DEFAULT_SEEDS = (1, 2)


@dataclass
class Calibration:
    """The result of a fit: the [unmodelled] keys, the FLC figures they give and the paper's."""

    parameters: dict
    objective: float
    fitted: dict       # (case, metric) -> simulated value (mean over seeds)
    ideal: dict        # the same for the idealised vehicle
    trials: int
    seeds: tuple

    def as_json(self) -> dict:
        def rows(values):
            return [{"case": c, "metric": m, "value": v} for (c, m), v in values.items()]

        return {"parameters": self.parameters, "objective": self.objective, "trials": self.trials,
                "seeds": list(self.seeds), "paper": rows(TARGETS), "calibrated": rows(self.fitted),
                "ideal": rows(self.ideal)}

    def toml(self) -> str:
        lines = ["# The [unmodelled] keys `slflc calibrate` fitted to the paper's FLC flights",
                 f"# (objective {self.objective:.4f} after {self.trials} trials, seeds "
                 f"{', '.join(map(str, self.seeds))}); vehicle_model = \"calibrated\" uses them.",
                 "[unmodelled]"]
        lines += [f"{k} = {v!r}" for k, v in self.parameters.items()]
        return "\n".join(lines) + "\n"


def case_with(case: str, unmodelled: dict, seed: int):
    """A case's scenario on the vehicle with ``unmodelled`` (its [unmodelled] keys). SL-FLC's
    sampled-loop check is left to the law flown: the fit flies FLC on vehicles whose delays may
    put SL-FLC's loop past its boundary."""
    data = case_studies.load_case(case).model_dump()
    data["unmodelled"] = dict(unmodelled)
    data["seed"] = seed
    return parse_scenario(data, case, sampled_check=False)


def flc_figures(unmodelled: dict, seeds: Sequence[int] = DEFAULT_SEEDS, law: str = "flc",
                threads: int = 0) -> dict:
    """``law``'s mean Euclidean and |z| errors in each case (mean over ``seeds``); a flight that
    does not complete counts as an error of 10 m. The flights fly in one call to the core on
    ``threads`` threads (0: every core)."""
    cases = list(dict.fromkeys(c for c, _ in TARGETS))
    jobs = [(case, seed) for case in cases for seed in seeds]
    flown = flight.simulate_many([(case_with(c, unmodelled, seed), law) for c, seed in jobs], threads)
    out = {}
    for case in cases:
        values = {metric: [] for c, metric in TARGETS if c == case}
        for (c, _), r in zip(jobs, flown):
            if c != case:
                continue
            if isinstance(r, Exception):
                raise r
            metrics = flight.metrics(r)
            for m in values:
                values[m].append(metrics[m] if r.status == "completed" else 10.0)
        for m, v in values.items():
            out[(case, m)] = float(np.mean(v))
    return dict(sorted(out.items()))


def objective(figures: dict) -> float:
    """Mean squared log ratio of the simulated figures against the paper's."""
    return float(np.mean([math.log(figures[k] / TARGETS[k]) ** 2 for k in TARGETS]))


def calibrate(out_dir: Path, trials: int = 300, seeds: Sequence[int] = DEFAULT_SEEDS,
              sampler_seed: int = 0, storage: str | None = None, progress: bool = True) -> Calibration:
    """Fit :data:`FITTED` with Optuna (TPE) so that FLC matches :data:`TARGETS`.

    Parameters
    ----------
    out_dir : pathlib.Path
        Where the study (SQLite, resumable: a rerun adds trials), ``calibrated.toml``,
        ``calibration.json`` and the figures go.
    trials : int
        Trials to run now (in [1, 100000]).
    seeds : sequence of int
        The flights' seeds each trial averages over.
    sampler_seed : int
        The TPE sampler's seed.
    storage : str, optional
        An Optuna storage URL; default ``sqlite:///DIR/calibration.db``.
    progress : bool
        Show Optuna's progress bar.

    Returns
    -------
    Calibration
    """
    import optuna

    if not (isinstance(trials, int) and 1 <= trials <= 100_000):
        raise InputError(f"trials: must be an integer in [1, 100000] (got {trials!r})")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    storage = storage or f"sqlite:///{out_dir / 'calibration.db'}"
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    study = open_study(storage, "slflc-calibrate", ["minimize"],
                       optuna.samplers.TPESampler(seed=sampler_seed))
    if not study.trials:
        study.enqueue_trial({k: lo for k, (lo, hi, log) in FITTED.items() if not log}
                            | {k: 2.0 for k, (lo, hi, log) in FITTED.items() if log})

    def trial_objective(trial) -> float:
        params = {k: trial.suggest_float(k, lo, hi, log=log) for k, (lo, hi, log) in FITTED.items()}
        figures = flc_figures(params, seeds)
        for (case, metric), value in figures.items():
            trial.set_user_attr(f"{case}.{metric}", value)
        return objective(figures)

    study.optimize(trial_objective, n_trials=trials, show_progress_bar=progress)
    best = dict(study.best_params)
    result = Calibration(parameters=best, objective=study.best_value,
                         fitted=flc_figures(best, seeds), ideal=flc_figures({}, seeds),
                         trials=len(study.trials), seeds=tuple(seeds))
    write_text(out_dir / "calibrated.toml", result.toml())
    write_text(out_dir / "calibration.json", json.dumps(result.as_json(), indent=2))
    _plot(study, result, out_dir / "figures")
    return result


def _plot(study, result: Calibration, figures: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures.mkdir(parents=True, exist_ok=True)
    values = [t.value for t in study.trials if t.value is not None]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(values, ".", alpha=0.5, label="trial")
    ax.plot(np.minimum.accumulate(values), "-", label="best so far")
    ax.set_xlabel("trial")
    ax.set_ylabel("mean squared log ratio to the paper")
    ax.set_yscale("log")
    ax.legend()
    ax.set_title("slflc calibrate: FLC against the paper")
    fit_texts(fig)
    save_figure(fig, figures / "calibration_history.png", dpi=120)
    plt.close(fig)

    keys = list(TARGETS)
    x = np.arange(len(keys))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, (name, data) in enumerate((("paper", TARGETS), ("idealised", result.ideal),
                                      ("calibrated", result.fitted))):
        ax.bar(x + (i - 1) * 0.27, [data[k] for k in keys], 0.27, label=name)
    ax.set_xticks(x, [f"{c}\n{'Euclid' if 'euclid' in m else '|z|'}" for c, m in keys])
    ax.set_ylabel("FLC mean error (m)")
    ax.legend()
    fit_texts(fig)
    save_figure(fig, figures / "calibration_flc.png", dpi=120)
    plt.close(fig)


#: alpha_d values (every axis) of the Remark 12 check
REMARK12_ALPHA_D = (0.2, 0.4, 0.5, 0.8, 1.2, 1.6)


def d_hat_oscillation(r, window_s: float = 1.0) -> float:
    """RMS (m/s^2) of the horizontal d_hat minus its moving average over ``window_s``: the
    high-frequency part of the disturbance estimate that Remark 12 describes."""
    n = max(1, int(round(window_s / float(np.median(np.diff(r.time))))))
    kernel = np.ones(n) / n
    out = []
    for axis in (0, 1):
        d = np.asarray(r.disturbance_estimate[axis], float)
        if len(d) <= 2 * n:
            return math.nan
        smooth = np.convolve(d, kernel, mode="same")
        out.append(np.mean((d[n:-n] - smooth[n:-n]) ** 2))
    return float(math.sqrt(np.mean(out)))


def remark12_sweep(unmodelled: dict, values: Sequence[float] = REMARK12_ALPHA_D,
                   threads: int = 1) -> list[dict]:
    """Case III's SL-FLC with alpha_d on every axis, on the vehicle with ``unmodelled``: the
    mean error and the d_hat oscillation of each (the flights in one call to the core, on
    ``threads`` threads: one in a pool's worker)."""
    scenarios = []
    for a in values:
        data = case_with("case_III", unmodelled, 1).model_dump()
        data["controller"]["disturbance_learning_rates"] = (a, a, a)
        data["controller"]["allow_unstable"] = True
        scenarios.append((parse_scenario(data, "case_III"), "sl_flc"))
    rows = []
    for a, r in zip(values, flight.simulate_many(scenarios, threads)):
        if isinstance(r, Exception):
            raise r
        rows.append({"alpha_d": a, "status": r.status,
                     "mean_euclidean_error_m": flight.metrics(r)["mean_euclidean_error_m"],
                     "d_hat_oscillation": d_hat_oscillation(r)})
    return rows
