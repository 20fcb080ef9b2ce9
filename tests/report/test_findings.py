"""The report's sentences follow its numbers: reverse the numbers and the sentences turn round."""

from __future__ import annotations

import numpy as np
import pytest

from slflc.sim.response import Response
from slflc.paper import case_studies
from slflc.report import prose
from slflc.paper import reproduce

CASES = ["case_I", "case_II", "case_III"]
LAWS = ["flc", "sl_flc", "flc_i", "dob_flc"]


def case_summary(euclidean: dict[str, list[float]], abs_z: dict[str, list[float]] | None = None) -> dict:
    """A summary of Cases I-III: law -> the three cases' mean Euclidean errors (and |z| ones)."""
    out = {}
    for i, case in enumerate(CASES):
        out[case] = {law: {"mean_euclidean_error_m": values[i],
                           "mean_abs_z_error_m": (abs_z or euclidean)[law][i]}
                     for law, values in euclidean.items()}
    return out


# Roughly what the simulation gives: DOB-FLC best everywhere, FLC worst.
AS_SIMULATED = {"flc": [0.11, 0.027, 0.20], "sl_flc": [0.022, 0.014, 0.067],
                "flc_i": [0.019, 0.020, 0.080], "dob_flc": [0.0097, 0.0059, 0.036]}
# The ordering reversed: FLC best everywhere, DOB-FLC worst.
REVERSED = {"flc": [0.0097, 0.0059, 0.036], "sl_flc": [0.019, 0.014, 0.067],
            "flc_i": [0.022, 0.020, 0.080], "dob_flc": [0.11, 0.027, 0.20]}


def test_lowest_names_the_best_law_of_each_case_and_its_margin():
    text = prose.lowest_sentence(case_summary(AS_SIMULATED), CASES, LAWS)
    assert text.startswith("DOB-FLC has the lowest mean Euclidean error in all three cases")
    assert "0.0097 m in case_I (48.9 % below FLC-I's 0.0190 m)" in text
    reversed_text = prose.lowest_sentence(case_summary(REVERSED), CASES, LAWS)
    assert reversed_text.startswith("FLC has the lowest mean Euclidean error in all three cases")
    assert "DOB-FLC has" not in reversed_text


def test_lowest_goes_case_by_case_when_the_winners_differ():
    mixed = {**AS_SIMULATED, "sl_flc": [0.022, 0.001, 0.067]}
    text = prose.lowest_sentence(case_summary(mixed), CASES, LAWS)
    assert text.startswith("Lowest mean Euclidean error in each case: DOB-FLC, 0.0097 m in case_I")
    assert "SL-FLC, 0.0010 m in case_II (83.1 % below DOB-FLC's 0.0059 m)" in text


def test_dominance_lists_what_holds_in_every_case_and_nothing_else():
    text = prose.dominance_sentence(case_summary(AS_SIMULATED), CASES, LAWS)
    assert text.startswith("In all three cases the mean Euclidean error of DOB-FLC is lower than "
                           "FLC's, SL-FLC's and FLC-I's")
    assert "that of SL-FLC, lower than FLC's" in text
    assert "SL-FLC, lower than FLC-I's" not in text  # FLC-I is lower in case_I
    reversed_text = prose.dominance_sentence(case_summary(REVERSED), CASES, LAWS)
    assert reversed_text.startswith("In all three cases the mean Euclidean error of FLC is lower "
                                    "than SL-FLC's, FLC-I's and DOB-FLC's")
    assert "of DOB-FLC is lower" not in reversed_text and "DOB-FLC, lower" not in reversed_text


def test_dominance_says_so_when_no_law_is_lower_in_every_case():
    crossing = {"flc": [1.0, 2.0, 3.0], "sl_flc": [2.0, 1.0, 3.5], "flc_i": [3.0, 3.0, 1.0],
                "dob_flc": [1.5, 4.0, 2.0]}
    text = prose.dominance_sentence(case_summary(crossing), CASES, LAWS)
    assert text == "No law has a lower mean Euclidean error than another in all three cases."


def test_head_to_head_in_every_case_some_cases_and_none():
    text, always = prose.head_to_head(case_summary(AS_SIMULATED), CASES, "dob_flc", "sl_flc")
    assert always and text.startswith("DOB-FLC has a lower mean Euclidean error than SL-FLC in all "
                                      "three cases here (by 55.9 % in case_I")
    some = {**AS_SIMULATED, "sl_flc": [0.022, 0.001, 0.067]}
    text, always = prose.head_to_head(case_summary(some), CASES, "dob_flc", "sl_flc")
    assert not always and "in 2 of 3 cases here" in text and text.endswith("but not in case_II")
    text, always = prose.head_to_head(case_summary(REVERSED), CASES, "dob_flc", "sl_flc")
    assert not always
    assert text == "DOB-FLC does not have a lower mean Euclidean error than SL-FLC in any case here"


def test_baselines_keep_the_strong_baseline_claim_only_when_it_holds():
    args = (case_studies.PAPER, CASES, LAWS, "2 /s")
    text = prose.baselines_sentence(case_summary(AS_SIMULATED), *args)
    assert text.startswith("FLC-I and DOB-FLC are not in the paper. With the paper's gains, DOB-FLC "
                           "(observer bandwidth 2 /s) has a lower mean Euclidean error than SL-FLC")
    assert "strong baseline" in text
    text = prose.baselines_sentence(case_summary(REVERSED), *args)
    assert "does not have a lower mean Euclidean error than SL-FLC" in text
    assert "strong baseline" not in text


def test_the_paper_comparison_follows_ours():
    paper = case_studies.PAPER
    lower = case_summary({law: [v / 10 for v in vals] for law, vals in AS_SIMULATED.items()})
    text = prose.horizontal_against_paper(lower, paper, CASES)
    assert text.startswith("Euclidean errors of case_I, case_II and case_III are lower than the "
                           "paper's for every law it reports (FLC and SL-FLC): the simulated")
    assert "not lower" not in text and "below the paper's" in text
    higher = case_summary({law: [v * 10 for v in vals] for law, vals in AS_SIMULATED.items()})
    text = prose.horizontal_against_paper(higher, paper, CASES)
    assert "perfect attitude loop" not in text
    assert text.startswith("In no case are our Euclidean errors lower than the paper's")
    assert "Ours are not lower than the paper's for FLC in case_I (1.1000 m against 0.1573 m)" in text
    assert "above the paper's" in text and "below" not in text


@pytest.mark.parametrize("ours, word, reason", [(0.02, "is lower than", True),
                                                (0.05, "is not lower than", False)])
def test_ground_effect_gives_its_reason_only_for_a_lower_error(ours, word, reason):
    text = prose.ground_effect_sentence(ours, 0.0369, 6.9, 0.125)
    assert f"({ours:.4f} m) {word} the paper's (0.0369 m)" in text
    assert "+6.9 % thrust at 0.125 m" in text
    assert ("because" in text) is reason


def test_learning_sentence_follows_the_gains():
    still = {"case_I": {"gain": "k_w", "gain_change_pct": 0.1, "d_hat": "d_hat_w",
                        "d_hat_change": 2.3, "position_outside_pct": 0.0,
                        "velocity_outside_pct": 3.0},
             "case_III": {"gain": "k_v", "gain_change_pct": 0.75, "d_hat": "d_hat_v",
                          "d_hat_change": 1.1, "position_outside_pct": 0.8,
                          "velocity_outside_pct": 48.0}}
    text = prose.learning_sentence(still, "0.15-0.2 m", "0.07 m/s")
    assert text.startswith("SL-FLC's gains hardly change here (at most 0.75 % of their initial "
                           "value, k_v in case_III")
    assert "velocity errors in up to 48.0 % (case_III)" in text
    assert text.endswith("(d_hat_w in case_I), so the learning is carried by d_hat.")
    moving = {c: {**f, "gain_change_pct": 40.0} for c, f in still.items()}
    text = prose.learning_sentence(moving, "0.15-0.2 m", "0.07 m/s")
    assert text.startswith("SL-FLC's gains change here (at most 40.00 %")
    assert "hardly" not in text and "carried by d_hat" not in text


def test_learning_measures_a_flight():
    n = 5
    t = np.linspace(0.0, 1.0, n)
    zeros = np.zeros(n)
    states = np.vstack([zeros, zeros, np.array([0, 0, 0.5, 0, 0]), zeros, zeros, zeros])
    signals = {f"{a}_ref": zeros for a in ("x", "y", "z", "vx", "vy", "vz")}
    gains = np.vstack([np.full(n, 4.0)] * 5 + [np.array([2.0, 2.0, 2.0, 2.2, 2.1])])
    r = Response(label="sl_flc", time=t, states=states, state_names=("x", "y", "z", "vx", "vy", "vz"),
                 inputs=np.zeros((1, n)), input_names=("u",), gains=gains,
                 gain_names=("k_x", "k_y", "k_z", "k_u", "k_v", "k_w"),
                 disturbance_estimate=np.vstack([zeros, np.linspace(0, -0.4, n), zeros]),
                 disturbance_names=("d_hat_u", "d_hat_v", "d_hat_w"), signals=signals)
    facts = prose.learning(r, (0.2, 0.15, 0.15), (0.07, 0.07, 0.07))
    assert facts["gain"] == "k_w" and facts["gain_change_pct"] == pytest.approx(10.0)
    assert facts["d_hat"] == "d_hat_v" and facts["d_hat_change"] == pytest.approx(0.4)
    assert facts["position_outside_pct"] == pytest.approx(20.0)  # one sample of five
    assert facts["velocity_outside_pct"] == 0.0


def test_second_order_and_growth_sentences_follow_their_numbers():
    labels = {"ncp": "NCP", "flc": "FLC", "flc_i": "FLC-I", "sl_flc": "SL-FLC"}
    s = {"ncp": {"rms_deviation_from_ncp": 0.0}, "flc": {"rms_deviation_from_ncp": 0.1},
         "flc_i": {"rms_deviation_from_ncp": 0.5}, "sl_flc": {"rms_deviation_from_ncp": 0.3}}
    assert prose.second_order_sentence(s, labels).startswith("Of the disturbed laws, FLC's x1 "
                                                                "stays closest to NCP's (RMS deviation 0.1000")
    growth = {"mass_drop": {"flc": 0.01, "sl_flc": 0.1, "dob_flc": 0.2},
              "wind": {"flc": 0.3, "sl_flc": 0.1, "dob_flc": 0.05}}
    text = prose.growth_sentence(growth)
    assert text.startswith("Here SL-FLC's grows less than FLC's in wind but not in mass_drop: ")
    assert text.endswith("the least growth is FLC's in mass_drop and DOB-FLC's in wind.")
    # with the bootstrap comparisons, "less" and "the least" only where their interval excludes 0
    paired = {"mass_drop": {"sl_flc_vs_flc": {"verdict": "higher"},
                            "least_vs_next": {"b": "sl_flc", "verdict": "lower"}},
              "wind": {"sl_flc_vs_flc": {"verdict": "indistinguishable"},
                       "least_vs_next": {"b": "sl_flc", "verdict": "indistinguishable"}}}
    text = prose.growth_sentence(growth, paired)
    assert text.startswith("Here SL-FLC's does not grow less than FLC's in any campaign (said where the 95 % bootstrap")
    assert text.endswith("DOB-FLC's in wind, not distinguishable from the next least (SL-FLC's in "
                         "wind) over these runs.")


def test_words():
    assert prose.listing([]) == "" and prose.listing(["a"]) == "a"
    assert prose.listing(["a", "b", "c"]) == "a, b and c"
    assert [prose.every(n) for n in (1, 2, 3)] == ["the one case", "both cases", "all three cases"]
    assert prose.span([0.2, 0.15, 0.15], "m") == "0.15-0.2 m" and prose.span([2.0], "/s") == "2 /s"
    assert prose.relative_span([-1.75, -37.6]) == "1.8 % to 37.6 % below"
    assert prose.relative_span([-3.0, 4.0]) == "from 3.0 % below to 4.0 % above"


def test_the_written_report_turns_round_with_the_numbers(tmp_path):
    """write_report itself, on a synthetic summary where DOB-FLC is worst and FLC best."""
    summary = case_summary(REVERSED)
    for case in CASES:
        summary[case]["improvement_pct"] = {"mean_euclidean_error": -50.0, "mean_abs_z_error": -60.0}
    reproduce.write_report(summary, tmp_path, ("cases",))
    md = (tmp_path / "report.md").read_text()
    assert "FLC has the lowest mean Euclidean error in all three cases" in md
    assert "DOB-FLC (observer bandwidth 2 /s) does not have a lower mean Euclidean error than SL-FLC" in md
    assert "beats SL-FLC in every case" not in md and "strong baseline" not in md
    assert "| case_I | mean abs z error | 80.05 % | -60.00 % | >= 60 % | NOT met |" in md
    assert "SL-FLC's gains" not in md  # no flights given: nothing said of the learning


def test_airframe_sentence_follows_the_numbers():
    required = {"case_I": ("mean_abs_z_error", 60.0)}
    tri = {"case_I": {"improvement_pct": {"mean_abs_z_error": 84.0}}}
    good = {"case_I": {"improvement_pct": {"mean_abs_z_error": 70.0}}}
    bad = {"case_I": {"improvement_pct": {"mean_abs_z_error": 40.0}}}
    assert "70.0 % (z) in case_I against 84.0 %" in prose.airframe_sentence(tri, good, ["case_I"], required, "quad")
    assert "in all" not in prose.airframe_sentence(tri, bad, ["case_I"], required, "quad")
    assert "0 of 1" in prose.airframe_sentence(tri, bad, ["case_I"], required, "quad")


def test_airframes_agree_sentence_names_the_largest_spread():
    m = lambda e: {"mean_euclidean_error_m": e}  # noqa: E731
    airframes = {"a": {"c": {"flc": m(0.10), "sl_flc": m(0.02)}},
                 "b": {"c": {"flc": m(0.11), "sl_flc": m(0.02)}}}
    s = prose.airframes_agree_sentence(airframes, ["c"], ["flc", "sl_flc"])
    assert "10.0 %" in s and "FLC in c" in s


def test_learning_against_its_pid_follows_the_numbers():
    # SL-FLC 10 % below its PID in case_I, 10 % above in case_II, equal in case_III
    errors = {"sl_flc": [0.09, 0.11, 0.05], "pid_equivalent": [0.10, 0.10, 0.05]}
    text = prose.learning_against_pid(case_summary(errors), CASES)
    assert "lowers the error by at least 1 % in case_I (Euclidean) and case_I (|z|);" in text
    assert "raises it by at least 1 % in case_II (Euclidean) and case_II (|z|);" in text
    assert "case_III (Euclidean) and case_III (|z|) are within 1 %" in text
    swapped = {"sl_flc": errors["pid_equivalent"], "pid_equivalent": errors["sl_flc"]}
    text = prose.learning_against_pid(case_summary(swapped), CASES)
    assert "lowers the error by at least 1 % in case_II (Euclidean)" in text
    assert "raises it by at least 1 % in case_I (Euclidean)" in text
    growth = {"mass_drop": {"sl_flc": 0.03, "pid_equivalent": 0.04}}
    assert "mass_drop 0.0300 m against 0.0400 m" in prose.learning_against_pid(
        case_summary(errors), CASES, growth=growth)


# ---- over seeds: the sentences follow the paired intervals, not the means ----------------------

def seed_rows(law: str, errors, failed=()):
    return [{"law": law, "seed": i + 1, "mean_euclidean_error_m": e, "mean_abs_z_error_m": e,
             "exit_status": ("diverged: tilted past 80 deg at t = 3.000000 s" if i in failed
                             else "completed: reached the end time")}
            for i, e in enumerate(errors)]


def seed_view(errors: dict, failed: dict | None = None) -> dict:
    """One case over ten seeds, compared as the seed study compares it."""
    from slflc.paper import seeds

    flights = {law: seed_rows(law, e, (failed or {}).get(law, ())) for law, e in errors.items()}
    return {"case_I": seeds.case_view(seeds.compare(flights))}


def test_over_seeds_a_lower_mean_that_the_paired_interval_does_not_bear_out_is_said_so():
    rng = np.random.default_rng(4)
    common = 0.05 + 0.01 * rng.standard_normal(10)
    # DOB-FLC's mean is lower than L1's, but by less than their seed-to-seed scatter
    view = seed_view({"dob_flc": common - 0.0002 + 0.003 * rng.standard_normal(10),
                      "l1": common + 0.003 * rng.standard_normal(10),
                      "flc": common + 0.05})
    c = view["case_I"]["paired"]["dob_flc"]["l1"]["mean_euclidean_error_m"]
    assert c["verdict"] == "indistinguishable"
    text = prose.lowest_sentence(view, ["case_I"], ["flc", "dob_flc", "l1"])
    best = min(("dob_flc", "l1"), key=lambda law: view["case_I"][law]["mean_euclidean_error_m"])
    assert "not distinguishable" in text and prose.label(best) in text
    dominance = prose.dominance_sentence(view, ["case_I"], ["flc", "dob_flc", "l1"])
    assert "lower than FLC's" in dominance and "lower than L1's" not in dominance
    assert "lower than DOB-FLC's" not in dominance


def test_over_seeds_a_law_that_failed_a_seed_is_ranked_nowhere():
    view = seed_view({"dob_flc": [0.001] * 9 + [9.0], "sl_flc": np.linspace(0.02, 0.021, 10),
                      "flc": np.linspace(0.1, 0.101, 10)}, failed={"dob_flc": (9,)})
    assert view["case_I"]["dob_flc"]["mean_euclidean_error_m"] == pytest.approx(0.001)
    assert prose.lowest(view, ["case_I"], ["flc", "sl_flc", "dob_flc"])["case_I"][0] == "sl_flc"
    assert not prose.is_lower(view, "case_I", "dob_flc", "flc")
    improvement = view["case_I"]["improvement_interval"]["mean_euclidean_error"]
    assert improvement["mean"] == pytest.approx(100 * np.mean(1 - np.linspace(0.02, 0.021, 10)
                                                             / np.linspace(0.1, 0.101, 10)))


def test_over_seeds_the_report_tables_failures_as_failures_never_as_errors(tmp_path):
    """The calibrated table: a law that diverged on every seed is 'failed 10 of 10', not the
    error figure of its diverged flights; the improvement's verdict is the whole interval's."""
    from slflc.paper import seeds

    flights = {"flc": seed_rows("flc", np.linspace(0.15, 0.16, 10)),
               "sl_flc": seed_rows("sl_flc", np.linspace(0.05, 0.09, 10)),
               "dob_flc": seed_rows("dob_flc", [14.4] * 10, failed=range(10))}
    entry = seeds.compare(flights)
    summary = {"seeds": {"seeds": list(range(1, 11)), "level": 0.95,
                         "calibrated": {case: entry for case in CASES}},
               "calibrated": {"unmodelled": {"setpoint_delay": 0.02}}}
    reproduce.write_report(summary, tmp_path, ("calibrated",))
    md = (tmp_path / "report.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| case_I | DOB-FLC | predicted |"))
    assert row.count("failed 10 of 10") == 2
    assert "14.4" not in md
    # 100 (FLC - SL-FLC) / FLC runs from 40 % to 44 %: Case III's 40 % requirement is met only
    # where the whole interval clears it
    lo = entry["improvement_pct"]["mean_euclidean_error"]["ci95"][0]
    assert ("required 40 %: met" in md) == (lo >= 40.0)
