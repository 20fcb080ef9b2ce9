"""Section V-B: the three experiments (Cases I-III) and their statistics (Figs. 8, 9 and 12).

Every law flies each case with the same seed. The statistics vary the seed (sensor noise,
turbulence, drop timing) over ten runs per level.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

import numpy as np

from slflc.sim import flight
from slflc.experiments.campaign_spec import STEADY_STATE_WINDOW_S
from slflc.scenario.schema import Scenario
from slflc.scenario.files import PACKAGED_SCENARIOS, load_scenario, parse_scenario
from slflc.core.errors import InputError
from slflc.report.statistics import growth  # noqa: F401  (case_studies.growth: the statistics')

CASES = {
    "case_I": "case_I_mass.toml",
    "case_II": "case_II_ground_effect.toml",
    "case_III": "case_III_wind.toml",
}

# The paper's reported numbers (Section V-B): mean Euclidean and mean |z| error (m).
PAPER = {
    "case_I": {"flc": (0.1573, 0.1103), "sl_flc": (0.0923, 0.0220), "z_improvement_pct": 80.05},
    "case_II": {"flc": (0.0803, 0.0369), "sl_flc": (0.0783, 0.0213), "z_improvement_pct": 42.27},
    "case_III": {"flc": (0.1713, None), "sl_flc": (0.0725, None), "euclidean_improvement_pct": 57.68},
}

MASS_DROP_LEVELS_G = (86, 200, 314, 457)   # the blocks of Case I released at once, cumulatively
FAN_SPEED_LEVELS = (3.5, 4.5, 5.5)           # m/s at the origin (Case III runs at 4.2-4.8)
RUNS_PER_LEVEL = 10


def scenario_path(case: str):
    """The packaged scenario file of ``case`` (a key of :data:`CASES`).

    Returns
    -------
    importlib.resources.abc.Traversable

    Raises
    ------
    KeyError
        For any other case (:func:`load_case` says which are known).
    """
    return PACKAGED_SCENARIOS / CASES[case]


def load_case(case: str) -> Scenario:
    """The validated scenario of a case.

    Parameters
    ----------
    case : str
        A key of :data:`CASES`.

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        For a case that is not in :data:`CASES`.
    """
    if case not in CASES:
        raise InputError(f"case: must be one of {', '.join(CASES)} (got {case!r})")
    with resources.as_file(scenario_path(case)) as path:
        return load_scenario(path)


@dataclass(frozen=True)
class StatisticsRun:
    """One run of a statistics campaign: a level, a seed and the scenario it flies.

    Parameters
    ----------
    study : str
        'mass_drop' or 'wind'.
    level : str
        The level as printed, e.g. '86 g' or '4.5 m/s'.
    run : int
        The run's number within its level.
    scenario : dict
        The scenario as a plain dict (cheap to send to a worker process).
    drop_time : float, optional
        The payload drop's time (s), for mass-drop runs.
    """

    study: str      # "mass_drop" or "wind"
    level: str      # e.g. "86 g" or "4.5 m/s"
    run: int
    scenario: dict  # Scenario as a plain dict (cheap to send to a worker)
    drop_time: float | None = None


def mass_drop_runs(runs: int = RUNS_PER_LEVEL, seed: int = 100) -> list[StatisticsRun]:
    """Figs. 8 and 9: hover at [0, 0, 1.5] and release one block of each level at a random time.

    Parameters
    ----------
    runs : int
        Runs per level (:data:`MASS_DROP_LEVELS_G`).
    seed : int
        Seeds the drop times and, offset per level and run, each run's scenario.

    Returns
    -------
    list of StatisticsRun
        Level by level, runs in order; 30 s each, the drop at a time in [8, 12) s.
    """
    base = load_case("case_I").model_dump()
    rng = np.random.default_rng(seed)
    jobs = []
    for grams in MASS_DROP_LEVELS_G:
        for run in range(runs):
            drop_time = float(rng.uniform(8.0, 12.0))
            s = dict(base)
            s.update(
                name=f"mass_drop_{grams}g_{run}",
                duration=30.0,
                seed=seed + 1000 * grams + run,
                trajectory={**base["trajectory"], "kind": "hover", "center": (0.0, 0.0, 1.5)},
                disturbances={**base["disturbances"],
                              "payload_drops": {"times": [drop_time], "masses": [grams / 1000]}},
            )
            jobs.append(StatisticsRun("mass_drop", f"{grams} g", run, s, drop_time))
    return jobs


def wind_runs(runs: int = RUNS_PER_LEVEL, seed: int = 200) -> list[StatisticsRun]:
    """Fig. 12: the Case III flight at three fan speeds.

    Parameters
    ----------
    runs : int
        Runs per fan speed (:data:`FAN_SPEED_LEVELS`).
    seed : int
        The base of each run's scenario seed (offset by speed and run).

    Returns
    -------
    list of StatisticsRun
        Speed by speed, runs in order; 41 s each.
    """
    base = load_case("case_III").model_dump()
    jobs = []
    for speed in FAN_SPEED_LEVELS:
        for run in range(runs):
            fans = [{**f, "speed_at_origin": speed} for f in base["disturbances"]["wind"]["fans"]]
            s = dict(base)
            s.update(
                name=f"wind_{speed}_{run}",
                duration=41.0,
                seed=seed + int(100 * speed) * 100 + run,
                disturbances={**base["disturbances"], "wind": {**base["disturbances"]["wind"], "fans": fans}},
            )
            jobs.append(StatisticsRun("wind", f"{speed:g} m/s", run, s))
    return jobs


def fly_statistics_run(job: StatisticsRun, law: str) -> dict:
    """Fly one law on one statistics run.

    Parameters
    ----------
    job : StatisticsRun
    law : str
        One of :data:`slflc.scenario.schema.LAWS`.

    Returns
    -------
    dict
        The run's study, level, run and law; ``mean_euclidean_error_m``,
        ``steady_state_mean_euclidean_error_m`` (the last :data:`STEADY_STATE_WINDOW_S` s) and
        ``exit_status``.
    """
    scenario = parse_scenario(job.scenario, job.scenario["name"])
    r = flight.simulate(scenario, law)
    e = flight.euclidean_error(r)
    steady = r.time >= scenario.duration - STEADY_STATE_WINDOW_S
    return {
        "study": job.study, "level": job.level, "run": job.run, "law": law,
        "mean_euclidean_error_m": float(e.mean()),
        "steady_state_mean_euclidean_error_m": float(e[steady].mean()),
        "exit_status": r.exit_status,
    }


def group_statistics(results: list[dict], levels: list[str], laws: list[str],
                     key: str = "mean_euclidean_error_m") -> dict:
    """Group per-run results by level and law.

    Parameters
    ----------
    results : list of dict
        As returned by :func:`fly_statistics_run`.
    levels, laws : list of str
        The levels and laws to group by, in the order wanted.
    key : str
        The value to collect.

    Returns
    -------
    dict
        level -> law -> per-run values, runs in run order.

    Raises
    ------
    KeyError
        For a result whose level or law is not among ``levels`` and ``laws``.
    """
    grouped = {level: {law: [] for law in laws} for level in levels}
    for r in sorted(results, key=lambda r: r["run"]):
        grouped[r["level"]][r["law"]].append(r[key])
    return grouped
