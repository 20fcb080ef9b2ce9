"""Flights over seeds, summarised: each law's mean error with its 95 % interval over the flights
that completed, the failures counted apart (with their reasons), and two laws compared on the
same seeds by the 95 % interval of their paired difference.

A comparison says "lower" or "higher" only where that interval excludes zero; otherwise the two
are indistinguishable over these seeds (and the report says so, whether or not the laws' own
intervals overlap).
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Mapping, Sequence

import numpy as np

from slflc.sim.status import FAILED, flight_exit_code

LEVEL = 0.95
MEASURES = ("mean_euclidean_error_m", "mean_abs_z_error_m")


def interval(values: Sequence[float], level: float = LEVEL) -> dict:
    """The mean of ``values`` and its Student-t interval at ``level`` (None for fewer than two)."""
    from scipy import stats

    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return {"n": 0, "mean": None, "ci95": None}
    if x.size == 1:
        return {"n": 1, "mean": float(x[0]), "ci95": None}
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    mean = float(x.mean())
    return {"n": int(x.size), "mean": mean, "ci95": [mean - half, mean + half]}


def _failed(row: Mapping) -> bool:
    return flight_exit_code(row["exit_status"]) == FAILED


def law_statistics(rows: Sequence[Mapping]) -> dict:
    """One law's flights (each with ``seed``, the MEASURES and ``exit_status``): how many flew,
    completed and failed (by the first words of their exit status), and each measure's mean
    and 95 % interval over the completed flights."""
    done = [r for r in rows if not _failed(r)]
    failures = Counter(r["exit_status"].split(" at t = ")[0] for r in rows if _failed(r))
    return {"seeds": len(rows), "completed": len(done), "failed": len(rows) - len(done),
            "failures": dict(failures),
            **{m: interval([r[m] for r in done]) for m in MEASURES}}


#: a difference of tracking errors smaller than this is no difference (m): a tenth of a
#: millimetre, half the motion capture's position noise
RESOLUTION_M = 1e-4


def _completed_pairs(a: Sequence[Mapping], b: Sequence[Mapping], measure: str) -> list[tuple]:
    """(a's, b's) ``measure`` on each seed both completed, in a's order."""
    by_seed = {r["seed"]: r for r in b if not _failed(r)}
    return [(r[measure], by_seed[r["seed"]][measure]) for r in a
            if not _failed(r) and r["seed"] in by_seed]


def paired_comparison(a: Sequence[Mapping], b: Sequence[Mapping], measure: str = MEASURES[0]) -> dict:
    """Law a against law b on the seeds both completed: the mean and 95 % interval of a - b,
    whether a is ``lower``, ``higher``, ``indistinguishable`` (the interval includes zero),
    ``the_same`` (the whole interval within :data:`RESOLUTION_M` of zero: a difference too small
    to mean anything, however certain) or ``not_comparable`` (fewer than two such seeds), and
    whether the laws' own intervals overlap."""
    pairs = _completed_pairs(a, b, measure)
    d = interval([x - y for x, y in pairs])
    lo_hi = d["ci95"]
    verdict = ("not_comparable" if lo_hi is None
               else "the_same" if -RESOLUTION_M < lo_hi[0] and lo_hi[1] < RESOLUTION_M
               else "indistinguishable" if lo_hi[0] <= 0.0 <= lo_hi[1]
               else "lower" if lo_hi[1] < 0.0 else "higher")
    ia = interval([r[measure] for r in a if not _failed(r)])["ci95"]
    ib = interval([r[measure] for r in b if not _failed(r)])["ci95"]
    overlap = None if ia is None or ib is None else bool(ia[0] <= ib[1] and ib[0] <= ia[1])
    return {"measure": measure, "pairs": len(pairs), "difference": d, "verdict": verdict,
            "intervals_overlap": overlap}


def paired_improvement(a: Sequence[Mapping], b: Sequence[Mapping], measure: str = MEASURES[0]) -> dict:
    """How much law a improves on law b, seed by seed, on the seeds both completed: the mean and
    95 % interval of 100 (b - a) / b (%), as :func:`interval` gives them."""
    return interval([100.0 * (y - x) / y for x, y in _completed_pairs(a, b, measure) if y])


def threshold_verdict(improvement: Mapping, need: float) -> str:
    """Whether an improvement's interval (:func:`paired_improvement`) clears ``need`` (%): "met"
    when the whole interval lies at or above it, "not met" when the whole interval lies below,
    "undecided" when it straddles it (or there is no interval)."""
    ci = improvement.get("ci95")
    if ci is None:
        return "undecided"
    return "met" if ci[0] >= need else "not met" if ci[1] < need else "undecided"


# ---- the statistics campaigns: growth of the error with the disturbance's level ------------------

#: bootstrap resamples for the growth's intervals, and the generator's seed (a fixed one: the
#: report is the same from the same flights)
RESAMPLES = 4000
BOOTSTRAP_SEED = 0


def growth(grouped: Mapping, law: str) -> float:
    """Rise of the median per-run error from the lowest to the highest level (m).

    Parameters
    ----------
    grouped : mapping
        level -> law -> per-run values (``slflc.paper.case_studies.group_statistics``), levels
        from the lowest to the highest.
    law : str
    """
    levels = list(grouped)
    return float(np.median(grouped[levels[-1]][law]) - np.median(grouped[levels[0]][law]))


def _resampled_growths(grouped: Mapping, laws: Sequence[str]) -> np.ndarray:
    """Each law's growth on RESAMPLES bootstrap resamples of the runs, (resamples, laws): the
    runs of the lowest and of the highest level are resampled apart (they fly other seeds), and
    each resample takes the same runs for every law (at one level the laws fly the same seeds)."""
    levels = list(grouped)
    low, high = (np.asarray([grouped[level][law] for law in laws], dtype=float)
                 for level in (levels[0], levels[-1]))
    rng = np.random.default_rng(BOOTSTRAP_SEED)
    pick_low = rng.integers(0, low.shape[1], size=(RESAMPLES, low.shape[1]))
    pick_high = rng.integers(0, high.shape[1], size=(RESAMPLES, high.shape[1]))
    return (np.median(high[:, pick_high], axis=2) - np.median(low[:, pick_low], axis=2)).T


def growth_interval(grouped: Mapping, law: str, level: float = LEVEL) -> dict:
    """``law``'s growth (:func:`growth`) and its percentile bootstrap interval at ``level``."""
    g = _resampled_growths(grouped, [law])[:, 0]
    q = 50.0 * (1.0 - level)
    return {"growth_m": growth(grouped, law), "ci95": [float(np.percentile(g, q)),
                                                       float(np.percentile(g, 100.0 - q))]}


def growth_comparison(grouped: Mapping, a: str, b: str, level: float = LEVEL) -> dict:
    """Law a's growth against law b's: the difference a - b, its percentile bootstrap interval
    (runs resampled as :func:`_resampled_growths` says), and the verdict in
    :func:`paired_comparison`'s words (``lower``, ``higher``, ``indistinguishable``,
    ``the_same``)."""
    g = _resampled_growths(grouped, [a, b])
    d = g[:, 0] - g[:, 1]
    q = 50.0 * (1.0 - level)
    lo, hi = float(np.percentile(d, q)), float(np.percentile(d, 100.0 - q))
    verdict = ("the_same" if -RESOLUTION_M < lo and hi < RESOLUTION_M
               else "indistinguishable" if lo <= 0.0 <= hi
               else "lower" if hi < 0.0 else "higher")
    return {"a": a, "b": b, "difference": {"mean": growth(grouped, a) - growth(grouped, b),
                                           "ci95": [lo, hi]}, "verdict": verdict}
