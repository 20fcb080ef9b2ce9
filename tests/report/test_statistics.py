"""Statistics over seeds: the intervals are Student-t's (as scipy computes them), failures are
counted apart and never averaged in, and a comparison is worded lower or higher only where the
interval of the paired difference excludes zero."""

import numpy as np
import pytest
from scipy import stats

from slflc.paper import seeds
from slflc.report import prose, statistics


def rows(law, errors, failed=()):
    return [{"law": law, "seed": i + 1, "mean_euclidean_error_m": e, "mean_abs_z_error_m": e / 2,
             "exit_status": ("diverged: tilted past 80 deg at t = 3.000000 s" if i in failed
                             else "completed: reached the end time")}
            for i, e in enumerate(errors)]


def test_the_interval_is_student_t_over_the_flights():
    x = [0.10, 0.12, 0.11, 0.13, 0.09, 0.10, 0.12, 0.11, 0.14, 0.10]
    got = statistics.interval(x)
    lo, hi = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert got["n"] == 10 and got["mean"] == pytest.approx(np.mean(x))
    assert got["ci95"] == pytest.approx([lo, hi])
    assert statistics.interval([0.1])["ci95"] is None and statistics.interval([])["mean"] is None


def test_failures_are_counted_apart_and_not_averaged_in():
    s = statistics.law_statistics(rows("l1", [0.1, 5.0, 0.1, 0.1], failed=(1,)))
    assert (s["seeds"], s["completed"], s["failed"]) == (4, 3, 1)
    assert s["failures"] == {"diverged: tilted past 80 deg": 1}
    assert s["mean_euclidean_error_m"]["mean"] == pytest.approx(0.1)


def test_a_comparison_is_lower_only_where_the_paired_interval_excludes_zero():
    rng = np.random.default_rng(1)
    base = 0.1 + 0.01 * rng.standard_normal(10)
    a = rows("sl_flc", base - 0.005 + 0.0005 * rng.standard_normal(10))
    b = rows("flc", base)
    c = statistics.paired_comparison(a, b)
    assert c["verdict"] == "lower" and c["difference"]["ci95"][1] < 0
    assert c["intervals_overlap"]  # paired, the seeds' common spread cancels
    noise = rows("pid_equivalent", base + 0.002 * rng.standard_normal(10))
    same = statistics.paired_comparison(b, noise)
    assert same["verdict"] == "indistinguishable"
    lo, hi = same["difference"]["ci95"]
    assert lo <= 0 <= hi
    # the words follow the verdict
    law_stats = {"flc": statistics.law_statistics(b), "pid_equivalent": statistics.law_statistics(noise)}
    text = prose.seed_comparison_sentence("case_I", "flc", "pid_equivalent",
                                          {statistics.MEASURES[0]: same}, law_stats)
    assert "indistinguishable" in text and " is lower" not in text and " is higher" not in text


def test_a_comparison_uses_only_seeds_both_completed():
    a = rows("sl_flc", [0.1] * 10, failed=(0, 1))
    b = rows("dob_flc", [0.2] * 10, failed=(2,))
    c = statistics.paired_comparison(a, b)
    assert c["pairs"] == 7
    assert statistics.paired_comparison(a, rows("l1", [0.2] * 10, failed=range(10)))["verdict"] == \
        "not_comparable"


def test_the_seeds_summary_compares_every_law_with_sl_flc():
    flights = []
    for law, e in (("sl_flc", 0.1), ("flc", 0.2)):
        for r in rows(law, [e + 0.001 * i for i in range(10)]):
            flights.append({**r, "case": "case_I", "vehicle_model": "ideal"})
    s = seeds.summarize(flights, ["flc", "sl_flc"])
    case = s["ideal"]["case_I"]
    assert set(case["laws"]) == {"flc", "sl_flc"} and "calibrated" not in s
    assert case["paired"]["sl_flc"]["flc"]["mean_euclidean_error_m"]["verdict"] == "lower"


def test_a_certain_but_negligible_difference_is_the_same_not_lower():
    """Two laws whose errors differ by 2e-7 m on every seed (frozen-gain SL-FLC against its
    PID): the paired interval excludes zero, but the difference means nothing."""
    base = 0.0215 + 0.0001 * np.random.default_rng(3).standard_normal(10)
    a, b = rows("sl_flc", base + 2e-7), rows("pid_equivalent", base)
    c = statistics.paired_comparison(a, b)
    assert c["verdict"] == "the_same" and c["difference"]["ci95"][0] > 0
    law_stats = {"sl_flc": statistics.law_statistics(a), "pid_equivalent": statistics.law_statistics(b)}
    text = prose.seed_comparison_sentence("case_I", "sl_flc", "pid_equivalent",
                                          {statistics.MEASURES[0]: c}, law_stats)
    assert "the same" in text and " is higher" not in text


def _campaign(low: dict, high: dict) -> dict:
    return {"low": {law: list(v) for law, v in low.items()}, "high": {law: list(v) for law, v in high.items()}}


def test_the_growth_s_bootstrap_interval_holds_the_rise_of_the_medians():
    rng = np.random.default_rng(3)
    g = _campaign({"flc": rng.normal(0.10, 0.01, 10)}, {"flc": rng.normal(0.30, 0.01, 10)})
    out = statistics.growth_interval(g, "flc")
    assert out["growth_m"] == pytest.approx(np.median(g["high"]["flc"]) - np.median(g["low"]["flc"]))
    lo, hi = out["ci95"]
    assert lo < out["growth_m"] < hi and 0.17 < lo and hi < 0.23
    assert statistics.growth_interval(g, "flc") == out  # a fixed generator: the same report


def test_a_growth_is_less_only_where_its_bootstrap_interval_excludes_zero():
    rng = np.random.default_rng(4)
    low = {law: rng.normal(0.05, 0.01, 10) for law in ("flc", "sl_flc", "indi")}
    high = {"flc": rng.normal(0.25, 0.01, 10), "sl_flc": rng.normal(0.08, 0.01, 10),
            "indi": rng.normal(0.08, 0.01, 10)}
    g = _campaign(low, high)
    assert statistics.growth_comparison(g, "sl_flc", "flc")["verdict"] == "lower"
    assert statistics.growth_comparison(g, "flc", "sl_flc")["verdict"] == "higher"
    # the same distribution: the interval of the difference straddles zero
    assert statistics.growth_comparison(g, "indi", "sl_flc")["verdict"] == "indistinguishable"
    same = _campaign({"a": low["flc"], "b": low["flc"]}, {"a": high["flc"], "b": high["flc"]})
    assert statistics.growth_comparison(same, "a", "b")["verdict"] == "the_same"
