"""``slflc calibrate``: fit the unmodelled dynamics so that the simulated FLC flies as the paper's.

The paper's vehicle differs from the idealised simulation in ways the paper names or implies (an
offboard path through ROS and MAVROS, a Pixhawk attitude loop, frame vibration, a battery). The
[unmodelled] section models them (``slflc/sim/unmodelled.hpp``); this module fits some of its
keys with Optuna so that **FLC** in the three cases matches the paper's FLC numbers (mean
Euclidean and mean |z| error, where the paper gives them), averaged over seeds. The fit never
flies SL-FLC: the SL-FLC, FLC-I and DOB-FLC rows that ``slflc reproduce`` then flies on the
calibrated vehicle are predictions.

The objective is the mean of the squared log ratios sim / paper over the paper's FLC figures, so
that a factor of two too large and too small cost the same. One fact of the paper's SL-FLC flights
is used, not their numbers: they flew, so a vehicle on which the stability check refuses the
paper's SL-FLC configuration in any case is pruned (:func:`refusal_of_the_papers_sl_flc`).

With real flights (``noise_from``), the noise keys a log shows directly (the gyro's vibration and
the velocity estimate's noise, :mod:`slflc.vehicle.measured_noise`) are searched only up to the
largest level those flights show, so that the fit cannot buy the paper's numbers with more noise
than a real vehicle has; the other keys are fitted to the paper's numbers alone. The result says
which is which (``provenance``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from slflc.sim import flight
from slflc.core.errors import InputError
from slflc.scenario.files import parse_scenario, toml_value
from slflc.scenario.schema import vehicle_model_file
from slflc.paper import case_studies
from slflc.paper.seeds import SEEDS
from slflc.report import statistics
from slflc.experiments.tune import open_study
from slflc.report.plots import save_fitted
from slflc.core.storage import write_text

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
    #: key -> (the largest level real flights show, the flight): its search's upper end
    real_bounds: dict = field(default_factory=dict)

    def provenance(self) -> dict:
        """Which keys real flights bounded (the level and the flight), which real levels lay
        above the search range (measured, binding nothing), and which keys were fitted to the
        paper (all of them, within their ranges)."""
        binding = {k: b for k, b in self.real_bounds.items() if b[0] < FITTED[k][1]}
        return {"bounded_by_real_flights": {k: [v, Path(log).name] for k, (v, log) in binding.items()},
                "measured_above_the_search_range": {k: [v, Path(log).name] for k, (v, log)
                                                    in self.real_bounds.items() if k not in binding},
                "fitted_to_the_paper": [k for k in FITTED]}

    def as_json(self) -> dict:
        def rows(values):
            return [{"case": c, "metric": m, "value": v} for (c, m), v in values.items()]

        return {"parameters": self.parameters, "objective": self.objective, "trials": self.trials,
                "seeds": list(self.seeds), "paper": rows(TARGETS), "calibrated": rows(self.fitted),
                "ideal": rows(self.ideal), "provenance": self.provenance()}

    def toml(self) -> str:
        lines = ["# The [unmodelled] keys `slflc calibrate` fitted to the paper's FLC flights",
                 f"# (objective {self.objective:.4f} after {self.trials} trials, seeds "
                 f"{', '.join(map(str, self.seeds))}); vehicle_model = \"calibrated\" uses them."]
        for k, (v, log) in self.real_bounds.items():
            lines.append(f"# {k}: the largest level real flights show is {v:.4g} ({Path(log).name}); "
                         + ("searched up to it" if v < FITTED[k][1]
                            else f"above the search range's {FITTED[k][1]:g}: binds nothing"))
        lines.append("[unmodelled]")
        lines += [f"{k} = {v!r}" for k, v in self.parameters.items()]
        lines.append("\n[provenance]")
        lines.append(f"fitted_to_the_paper = {toml_value(self.provenance()['fitted_to_the_paper'])}")
        for table in ("bounded_by_real_flights", "measured_above_the_search_range"):
            if self.provenance()[table]:
                lines.append(f"\n[provenance.{table}]")
                lines += [f"{k} = {toml_value(v)}" for k, v in self.provenance()[table].items()]
        return "\n".join(lines) + "\n"


def case_with(case: str, unmodelled: dict, seed: int):
    """A case's scenario on the vehicle with ``unmodelled`` (its [unmodelled] keys). SL-FLC's
    sampled-loop check is left to the law flown: the fit flies FLC on vehicles whose delays may
    put SL-FLC's loop past its boundary."""
    data = case_studies.load_case(case).model_dump()
    data["unmodelled"] = dict(unmodelled)
    data["seed"] = seed
    return parse_scenario(data, case, sampled_check=False)


def refusal_of_the_papers_sl_flc(unmodelled: dict) -> str | None:
    """Why the stability check would refuse the paper's SL-FLC in a case on the vehicle with
    ``unmodelled``, or None. The paper flew SL-FLC in all three cases with these learning rates:
    a vehicle on which the check refuses them is not the paper's vehicle, whatever FLC does."""
    for case in dict.fromkeys(c for c, _ in TARGETS):
        data = case_with(case, unmodelled, 1).model_dump()
        try:
            parse_scenario(data, case)
        except InputError as exc:
            return str(exc)
    return None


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


def search_ranges(real_bounds: dict) -> dict:
    """:data:`FITTED` with each upper end capped by its real flights' level, if any."""
    out = {}
    for k, (lo, hi, log) in FITTED.items():
        if k in real_bounds:
            hi = max(lo, min(hi, float(real_bounds[k][0])))
        out[k] = (lo, hi, log)
    return out


def calibrate(out_dir: Path, trials: int = 300, seeds: Sequence[int] = DEFAULT_SEEDS,
              sampler_seed: int = 0, storage: str | None = None, progress: bool = True,
              real_bounds: dict | None = None) -> Calibration:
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
    real_bounds : dict, optional
        key -> (level, log): each key searched only up to the level real flights show
        (:func:`slflc.vehicle.measured_noise.bounds`).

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

    real_bounds = dict(real_bounds or {})
    ranges = search_ranges(real_bounds)
    study = _open_calibration_study(storage, ranges, real_bounds, sampler_seed)
    trial_objective = _trial_objective(ranges, seeds)
    study.optimize(trial_objective, n_trials=trials, show_progress_bar=progress)
    best = dict(study.best_params)
    result = Calibration(parameters=best, objective=study.best_value,
                         fitted=flc_figures(best, seeds), ideal=flc_figures({}, seeds),
                         trials=len(study.trials), seeds=tuple(seeds), real_bounds=real_bounds)
    write_text(out_dir / "calibrated.toml", result.toml())
    write_text(out_dir / "calibration.json", json.dumps(result.as_json(), indent=2))
    _plot(study, result, out_dir / "figures")
    return result


def _open_calibration_study(storage: str, ranges: dict, real_bounds: dict, sampler_seed: int):
    """The study (a study per search space: bounded and unbounded fits share no trials), its
    first trial the idealised vehicle."""
    import optuna

    name = "slflc-calibrate-sl_flc_flies" + "".join(f"-{k}<{ranges[k][1]:.4g}" for k in sorted(real_bounds))
    study = open_study(storage, name, ["minimize"], optuna.samplers.TPESampler(seed=sampler_seed))
    if not study.trials:
        study.enqueue_trial({k: lo for k, (lo, hi, log) in ranges.items() if not log}
                            | {k: 2.0 for k, (lo, hi, log) in ranges.items() if log})
    return study


def _trial_objective(ranges: dict, seeds):
    """A trial: the keys drawn in ``ranges``; pruned where the paper's SL-FLC would be refused."""
    import optuna

    def trial_objective(trial) -> float:
        params = {k: trial.suggest_float(k, lo, hi, log=log) for k, (lo, hi, log) in ranges.items()}
        refused = refusal_of_the_papers_sl_flc(params)
        if refused is not None:
            trial.set_user_attr("refused", refused)
            raise optuna.TrialPruned(refused)
        figures = flc_figures(params, seeds)
        for (case, metric), value in figures.items():
            trial.set_user_attr(f"{case}.{metric}", value)
        return objective(figures)

    return trial_objective


def shipped_provenance() -> dict:
    """The shipped calibrated vehicle's [provenance]: which keys real flights bounded, which the
    paper's numbers fitted ({} for a file without one)."""
    return vehicle_model_file("calibrated").get("provenance", {})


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
    ax.legend(loc="best")
    ax.set_title("slflc calibrate: FLC against the paper")
    save_fitted(fig, figures / "calibration_history.png", dpi=120)
    plt.close(fig)

    keys = list(TARGETS)
    x = np.arange(len(keys))
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, (name, data) in enumerate((("paper", TARGETS), ("idealised", result.ideal),
                                      ("calibrated", result.fitted))):
        ax.bar(x + (i - 1) * 0.27, [data[k] for k in keys], 0.27, label=name)
    ax.set_xticks(x, [f"{c}\n{'Euclid' if 'euclid' in m else '|z|'}" for c, m in keys])
    ax.set_ylabel("FLC mean error (m)")
    ax.legend(loc="best")
    save_fitted(fig, figures / "calibration_flc.png", dpi=120)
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
                   threads: int = 1, seeds: Sequence[int] = SEEDS) -> list[dict]:
    """Case III's SL-FLC with alpha_d on every axis, on the vehicle with ``unmodelled``, on each
    of ``seeds``: per value, the mean error over the flights that completed and the d_hat
    oscillation over every flight, each its mean with its 95 % interval, and how many flights
    ended early (the flights in one call to the core, on ``threads`` threads: one in a pool's
    worker)."""
    scenarios = []
    for a in values:
        data = case_with("case_III", unmodelled, 1).model_dump()
        data["controller"]["disturbance_learning_rates"] = (a, a, a)
        data["controller"]["allow_unstable"] = True
        s = parse_scenario(data, "case_III")
        scenarios += [(s, "sl_flc", seed) for seed in seeds]
    flown = iter(flight.simulate_many(scenarios, threads))
    rows = []
    for a in values:
        responses = [next(flown) for _ in seeds]
        for r in responses:
            if isinstance(r, Exception):
                raise r
        completed = [r for r in responses if r.completed]
        error = statistics.interval([flight.metrics(r)["mean_euclidean_error_m"] for r in completed])
        oscillation = statistics.interval([d_hat_oscillation(r) for r in responses])
        rows.append({"alpha_d": a, "seeds": len(seeds), "failed": len(responses) - len(completed),
                     "status": "completed" if len(completed) == len(responses) else
                     f"{next(r.status for r in responses if not r.completed)} "
                     f"({len(responses) - len(completed)} of {len(seeds)})",
                     "mean_euclidean_error_m": error["mean"], "mean_euclidean_error_ci95": error["ci95"],
                     "d_hat_oscillation": oscillation["mean"], "d_hat_oscillation_ci95": oscillation["ci95"]})
    return rows
