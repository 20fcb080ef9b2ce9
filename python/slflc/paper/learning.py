"""What SL-FLC's learning does, measured: Remark 12's disturbance learning rate against the
stability boundaries, gain growth against motion-capture noise, and an hour of Case III with the
paper's learning and with the robust preset.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from slflc.scenario import configuration, stability
from slflc.sim import flight
from slflc.report import plots
from slflc.scenario.files import parse_scenario
from slflc.paper import case_studies
from slflc.paper.seeds import SEEDS
from slflc.report import statistics
from slflc.experiments.onset import LOST
from slflc import _core

#: alpha_d on all three axes for the Remark 12 sweep (Case III's, eq. 56, is 0.4)
ALPHA_D = (0.1, 0.25, 0.4, 0.6, 1.0, 1.6, 2.0, 2.2, 2.4, 3.0, 4.0, 6.0)
#: motion-capture position noise (m, standard deviation) for the gain-growth sweep
NOISE = (0.0002, 0.001, 0.002, 0.005)
LONG_FLIGHT_S = 3600.0


def _case(case: str, **controller):
    data = case_studies.load_case(case).model_dump()
    data["controller"].update(controller)
    data["controllers"] = ["sl_flc"]
    return data


def alpha_d_sweep(values=ALPHA_D, seeds=SEEDS) -> list[dict]:
    """Case III flown with alpha_d = value on every axis (allow_unstable: nothing refused), on
    each of ``seeds`` (in one call to the core): per value, the mean error over the flights that
    completed with its 95 % interval, the largest error among them (over every flight where none
    completed), the status (how many ended early, and how) and on how many seeds the trajectory was
    lost (``lost``: on any)."""
    runs = [(parse_scenario(_case("case_III", disturbance_learning_rates=(a, a, a), allow_unstable=True)),
             "sl_flc", seed) for a in values for seed in seeds]
    flown = iter(flight.simulate_many(runs, threads=1))
    rows = []
    for a in values:
        responses = [next(flown) for _ in seeds]
        m = [flight.metrics(r) for r in responses]
        completed = [x for r, x in zip(responses, m) if r.completed]
        shown = completed or m  # a diverged flight has no error figure, unless none completed
        ended = [r.status for r in responses if not r.completed]
        lost = sum((not r.completed) or x["max_euclidean_error_m"] > LOST for r, x in zip(responses, m))
        spread = statistics.interval([x["mean_euclidean_error_m"] for x in shown])
        rows.append({"alpha_d": a, "mean_euclidean_error_m": spread["mean"], "ci95": spread["ci95"],
                     "max_euclidean_error_m": max(x["max_euclidean_error_m"] for x in shown),
                     "status": ("completed" if not ended else
                                f"{ended[0]} ({len(ended)} of {len(seeds)})" if len(ended) < len(seeds)
                                else ended[0]),
                     "seeds": len(seeds), "lost_seeds": int(lost), "lost": bool(lost)})
    return rows


def boundaries(sweep: list[dict]) -> dict:
    """alpha_d (the same on every axis, as in the sweep) at which each check says the loop loses
    stability -- the lowest over the three axes, with the axis that sets it -- and where the
    sweep first lost the trajectory; math.inf (None in JSON) where a check finds no boundary."""
    s = parse_scenario(_case("case_III", allow_unstable=True))
    params = configuration.axis_params(s, "sl_flc")
    eq30 = min(next((a for a in np.geomspace(1e-3, 1e3, 400) if _eq30_unstable(p, a)), math.inf)
               for p in params)
    observed = next((row["alpha_d"] for row in sweep if row["lost"]), math.inf)
    out = {"eq30": eq30, "observed": observed}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for key, vehicle, upper in (("sampled", False, 1e4), ("sampled_with_response", True, 50.0)):
            per_axis = [stability.alpha_d_boundary(s, i, vehicle=vehicle, upper=upper) for i in range(3)]
            out[key] = min(per_axis)
            out[f"{key}_axis"] = stability.AXES[int(np.argmin(per_axis))]
    return out


def _eq30_unstable(p, alpha_d: float) -> bool:
    return _core.stability_verdict(p.k1_initial, p.k2_initial, p.k1_des, p.k2_des, alpha_d) != "stable"


def noise_sweep(levels=NOISE, seeds=SEEDS) -> list[dict]:
    """Case I's SL-FLC with more motion-capture noise, on each of ``seeds``: how far each gain
    moves over the flight (its mean over the seeds) and the mean error with its 95 % interval."""
    runs = []
    for sigma in levels:
        data = _case("case_I")
        data["sensors"]["position_noise"] = sigma
        runs += [(parse_scenario(data), "sl_flc", seed) for seed in seeds]
    flown = iter(flight.simulate_many(runs, threads=1))
    rows = []
    for sigma in levels:
        responses = [next(flown) for _ in seeds]
        growth = np.mean([r.gains[:, -1] - r.gains[:, 0] for r in responses], axis=0)
        error = statistics.interval([flight.metrics(r)["mean_euclidean_error_m"] for r in responses])
        rows.append({"position_noise_m": sigma,
                     **{f"growth_{name}": float(g) for name, g in zip(responses[0].gain_names, growth)},
                     "mean_euclidean_error_m": error["mean"], "ci95": error["ci95"], "seeds": len(seeds)})
    return rows


#: what the hour-long flights record: the metrics' fields and the gains (the whole record of an
#: hour is 150 MB a flight)
LONG_FLIGHT_COLUMNS = (*flight.METRIC_COLUMNS, *flight.GAIN_NAMES)


def long_flights(duration: float = LONG_FLIGHT_S) -> dict:
    """Case III for ``duration`` s with the paper's learning and with the robust preset (both in
    one call to the core; each records LONG_FLIGHT_COLUMNS)."""
    names, runs = [], []
    for name, robust in (("paper", False), ("robust", True)):
        data = _case("case_III", robust_learning=robust)
        data["duration"] = duration
        names.append(name)
        runs.append((parse_scenario(data), "sl_flc"))
    out = {}
    for name, r in zip(names, flight.simulate_many(runs, threads=1, columns=LONG_FLIGHT_COLUMNS)):
        if isinstance(r, Exception):
            raise r  # as flying it alone would have
        out[name] = r
    return out


def run(out_dir: Path) -> dict:
    """The whole study: figures under DIR/figures/learning/, the summary's ``learning`` object."""
    figures = Path(out_dir) / "figures" / "learning"
    sweep = alpha_d_sweep()
    bounds = boundaries(sweep)
    noise = noise_sweep()
    hour = long_flights()
    plots.remark_12(sweep, bounds, figures / "remark_12_alpha_d.png",
                    paper_rate=case_studies.load_case("case_III").controller.disturbance_learning_rates[0])
    plots.gain_growth_with_noise(noise, figures / "gain_growth_noise.png")
    plots.long_flight_gains(hour, figures / "long_flight_gains.png")
    finite = lambda v: None if not math.isfinite(v) else float(v)  # noqa: E731
    return {
        "alpha_d_sweep": sweep,
        "alpha_d_boundaries": {k: (finite(v) if isinstance(v, float) else v) for k, v in bounds.items()},
        "paper_alpha_d": case_studies.load_case("case_III").controller.disturbance_learning_rates[0],
        "noise_sweep": noise,
        "long_flight": {
            name: {"duration_s": float(r.time[-1]),
                   "initial_gains": [float(g) for g in r.gains[:, 0]],
                   "final_gains": [float(g) for g in r.gains[:, -1]],
                   "largest_gain_change": float(np.abs(r.gains - r.gains[:, :1]).max()),
                   "mean_euclidean_error_m": flight.metrics(r)["mean_euclidean_error_m"]}
            for name, r in hour.items()},
    }
