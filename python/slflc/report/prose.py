"""What the ``slflc reproduce`` report says about its numbers, computed from those numbers.

Every sentence here that compares laws, cases or the paper, or quotes a number, is built from the
summary (or the flights) it describes, so that it stays true whatever the numbers are. The
functions take plain dicts (the objects of summary.json) and return sentences; none writes files.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from slflc.sim.response import Response
from slflc.scenario.schema import LAW_LABELS
from slflc.report import statistics

#: Below this largest relative change (%) SL-FLC's gains are said to "hardly change".
HARDLY_CHANGE_PCT = 5.0
#: A disturbance estimate that moves by more than this (m/s^2) is said to carry the learning.
D_HAT_MOVES = 0.1

_COUNT_WORDS = {3: "three", 4: "four", 5: "five"}
EUCLIDEAN = "mean_euclidean_error_m"
ABS_Z = "mean_abs_z_error_m"


# ---- words ------------------------------------------------------------------------------------

def label(law: str) -> str:
    """The printed name of a law.

    Parameters
    ----------
    law : str
        E.g. 'sl_flc'.

    Returns
    -------
    str
        E.g. 'SL-FLC'; a name that is not a law is returned as it is.
    """
    return LAW_LABELS.get(law, law)


def listing(items: Sequence[str]) -> str:
    """Words joined as in prose.

    Parameters
    ----------
    items : sequence of str

    Returns
    -------
    str
        '', 'a', 'a and b', 'a, b and c', ...
    """
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + " and " + items[-1]


def every(count: int, noun: str = "case") -> str:
    """All of ``count`` things, in words.

    Parameters
    ----------
    count : int
        At least 1.
    noun : str
        The thing, singular.

    Returns
    -------
    str
        'the one case', 'both cases', 'all three cases', ...
    """
    if count == 1:
        return f"the one {noun}"
    if count == 2:
        return f"both {noun}s"
    return f"all {_COUNT_WORDS.get(count, count)} {noun}s"


def span(values: Sequence[float], unit: str = "") -> str:
    """The range of some values, printed.

    Parameters
    ----------
    values : sequence of float
        At least one.
    unit : str
        Printed after the numbers.

    Returns
    -------
    str
        '0.07 m/s' when all are equal, else the lowest and the highest: '0.15-0.2 m'.
    """
    lo, hi = min(values), max(values)
    suffix = f" {unit}" if unit else ""
    return f"{lo:g}{suffix}" if lo == hi else f"{lo:g}-{hi:g}{suffix}"


def relative_span(changes: Sequence[float]) -> str:
    """The range of signed percent changes, in words.

    Parameters
    ----------
    changes : sequence of float
        At least one; negative is below.

    Returns
    -------
    str
        E.g. '1.8 % to 37.6 % below', '5.0 % above', 'from 3.0 % below to 4.0 % above' or
        'equal to'; it reads before "the paper's" or the like.
    """
    lo, hi = min(changes), max(changes)
    if hi < 0:
        a, b = sorted((-lo, -hi))
        return f"{a:.1f} % below" if a == b else f"{a:.1f} % to {b:.1f} % below"
    if lo > 0:
        return f"{lo:.1f} % above" if lo == hi else f"{lo:.1f} % to {hi:.1f} % above"
    if lo == hi == 0:
        return "equal to"
    return f"from {-lo:.1f} % below to {hi:.1f} % above"


def percent_below(value: float, reference: float) -> float:
    """How far ``value`` lies below ``reference``.

    Parameters
    ----------
    value, reference : float

    Returns
    -------
    float
        100 (reference - value) / reference (negative when above); 0 for a zero reference.
    """
    return 100.0 * (reference - value) / reference if reference else 0.0


# ---- Cases I-III: the laws against each other --------------------------------------------------

def over_seeds(summary: Mapping, case: str) -> bool:
    """Whether ``summary[case]`` holds flights over seeds (:func:`slflc.paper.seeds.case_view`),
    compared by their paired intervals, rather than one flight a law."""
    return "paired" in summary[case]


def is_lower(summary: Mapping, case: str, a: str, b: str, key: str = EUCLIDEAN) -> bool:
    """Whether law ``a``'s ``key`` is lower than law ``b``'s in ``case``: over seeds, only where
    ``a`` completed every seed and the paired difference's interval lies below zero (and
    beyond the errors' resolution); for one flight a law, by value."""
    if over_seeds(summary, case):
        return (summary[case][a]["failed"] == 0 and summary[case][a][key] is not None
                and summary[case]["paired"][a][b][key]["verdict"] == "lower")
    return summary[case][a][key] < summary[case][b][key]


def _rankable(summary: Mapping, case: str, law: str, key: str) -> bool:
    """A law takes part in a ranking only where it completed every flight."""
    entry = summary[case][law]
    return entry[key] is not None and not entry.get("failed", 0)


def lowest(summary: Mapping, cases: Sequence[str], laws: Sequence[str], key: str = EUCLIDEAN) -> dict:
    """The law with the lowest ``key`` in each case, and the one after it.

    Parameters
    ----------
    summary : mapping
        summary.json's objects: case -> law -> metric -> value (or a seed view, whose laws
        that failed a seed are left out of the ranking).
    cases, laws : sequence of str
        The cases and laws to compare; ties go to the law named first.
    key : str
        The metric, e.g. 'mean_euclidean_error_m'.

    Returns
    -------
    dict
        case -> (best law, its value, next law or None, its value or None); a case where no
        law completed every flight is left out.
    """
    out = {}
    for case in cases:
        ranked = sorted((law for law in laws if _rankable(summary, case, law, key)),
                        key=lambda law: summary[case][law][key])
        if not ranked:
            continue
        best, runner = ranked[0], ranked[1] if len(ranked) > 1 else None
        out[case] = (best, summary[case][best][key], runner,
                     None if runner is None else summary[case][runner][key])
    return out


def _margin(best: str, value: float, runner: str | None, runner_value: float | None,
            distinct: bool = True) -> str:
    """'50.2 % below FLC-I's 0.0195 m' (or a tie, or, over seeds where the paired interval
    does not separate them, not distinguishable), or '' when there is no other law."""
    if runner is None:
        return ""
    if value == runner_value:
        return f"tied with {label(runner)}"
    if not distinct:
        return (f"{percent_below(value, runner_value):.1f} % below {label(runner)}'s "
                f"{runner_value:.4f} m, not distinguishable from it over these seeds")
    return f"{percent_below(value, runner_value):.1f} % below {label(runner)}'s {runner_value:.4f} m"


def lowest_sentence(summary: Mapping, cases: Sequence[str], laws: Sequence[str],
                    key: str = EUCLIDEAN, measure: str = "mean Euclidean error") -> str:
    """One sentence: which law has the lowest ``measure`` in each case, and by how much.

    Parameters
    ----------
    summary, cases, laws, key
        As for :func:`lowest`.
    measure : str
        The metric's name in the sentence.

    Returns
    -------
    str
        E.g. 'DOB-FLC has the lowest mean Euclidean error in all three cases: 0.0097 m in
        case_I (50.2 % below FLC-I's 0.0195 m), ...'; over seeds, a margin the paired interval
        does not bear out is said to be so.
    """
    best = lowest(summary, cases, laws, key)
    if not best:
        return f"No law completed every flight of any case, so none is ranked by its {measure}."

    def detail(case, b, name=""):
        seeded = b[2] is not None and over_seeds(summary, case)
        distinct = not seeded or is_lower(summary, case, b[0], b[2], key)
        margin = _margin(*b, distinct=distinct)
        if seeded and distinct and summary[case]["paired"][b[0]][b[2]][key]["intervals_overlap"]:
            margin += ("; their own intervals overlap, the paired difference on the same seeds "
                       "separates them")
        return f"{name}{b[1]:.4f} m in {case}" + (f" ({margin})" if margin else "")

    winners = {b[0] for b in best.values()}
    if len(winners) == 1 and len(best) == len(cases):
        details = listing([detail(case, b) for case, b in best.items()])
        return f"{label(winners.pop())} has the lowest {measure} in {every(len(cases))}: {details}."
    details = listing([detail(case, b, f"{label(b[0])}, ") for case, b in best.items()])
    return f"Lowest {measure} in each case: {details}."


def lower_in_every_case(summary: Mapping, cases: Sequence[str], laws: Sequence[str],
                        key: str = EUCLIDEAN) -> list[tuple[str, str]]:
    """Every pair (a, b) of ``laws`` where a's ``key`` is lower than b's in each of ``cases``.

    Parameters
    ----------
    summary, cases, laws, key
        As for :func:`lowest`.

    Returns
    -------
    list of (str, str)
        In the order of ``laws``; empty when no law is lower than another in every case.
    """
    return [(a, b) for a in laws for b in laws
            if a != b and cases and all(is_lower(summary, c, a, b, key) for c in cases)]


def dominance_sentence(summary: Mapping, cases: Sequence[str], laws: Sequence[str],
                       key: str = EUCLIDEAN, measure: str = "mean Euclidean error") -> str:
    """One sentence: which laws have a lower ``measure`` than which others in every case.

    Parameters
    ----------
    summary, cases, laws, key, measure
        As for :func:`lowest_sentence`.

    Returns
    -------
    str
        E.g. "In all three cases the mean Euclidean error of DOB-FLC is lower than FLC's, FLC-I's
        and SL-FLC's; that of SL-FLC, lower than FLC's.", or says that no law is.
    """
    pairs = lower_in_every_case(summary, cases, laws, key)
    if not pairs:
        return f"No law has a lower {measure} than another in {every(len(cases))}."
    clauses = []
    winners = dict.fromkeys(a for a, _ in pairs)
    for a in sorted(winners, key=lambda w: -sum(x == w for x, _ in pairs)):  # the strongest first
        beaten = listing([f"{label(b)}'s" for x, b in pairs if x == a])
        clauses.append(f"that of {label(a)}, lower than {beaten}" if clauses
                       else f"the {measure} of {label(a)} is lower than {beaten}")
    seeds = " (by the paired interval over the seeds)" if cases and over_seeds(summary, cases[0]) else ""
    return f"In {every(len(cases))}{seeds} " + "; ".join(clauses) + "."


def head_to_head(summary: Mapping, cases: Sequence[str], a: str, b: str, key: str = EUCLIDEAN,
                 measure: str = "mean Euclidean error", note: str = "") -> tuple[str, bool]:
    """How often law ``a`` has a lower ``measure`` than law ``b``, and by how much.

    Parameters
    ----------
    summary, cases, key, measure
        As for :func:`lowest_sentence`.
    a, b : str
        The two laws.
    note : str
        Said of ``a`` in brackets after its name, e.g. 'observer bandwidth 2 /s'.

    Returns
    -------
    sentence : str
        A clause without a capital or a full stop, e.g. "DOB-FLC has a lower mean Euclidean
        error than SL-FLC in all three cases here (by 55.0 % in case_I, 59.4 % in case_II and
        45.5 % in case_III)".
    in_every_case : bool
        Whether ``a`` is lower in every case.
    """
    who = f"{label(a)} ({note})" if note else label(a)
    lower = [c for c in cases if is_lower(summary, c, a, b, key)]
    margins = listing([f"{percent_below(summary[c][a][key], summary[c][b][key]):.1f} % in {c}"
                       for c in lower])
    if cases and len(lower) == len(cases):
        return (f"{who} has a lower {measure} than {label(b)} in {every(len(cases))} here "
                f"(by {margins})"), True
    if not lower:
        return f"{who} does not have a lower {measure} than {label(b)} in any case here", False
    rest = [c for c in cases if c not in lower]
    return (f"{who} has a lower {measure} than {label(b)} in {len(lower)} of {len(cases)} cases "
            f"here (by {margins}) but not in {listing(rest)}"), False


# ---- Cases I-III: ours against the paper's -----------------------------------------------------

def against_paper(summary: Mapping, paper: Mapping, cases: Sequence[str], index: int,
                  key: str) -> list[tuple[str, str, float, float]]:
    """(case, law, ours, paper's) for every law the paper reports a value of.

    Parameters
    ----------
    summary : mapping
        case -> law -> metric -> value.
    paper : mapping
        case -> law -> (mean Euclidean, mean |z|) with None where the paper gives none, as
        :data:`slflc.paper.case_studies.PAPER`; keys that are not laws in ``summary`` are ignored.
    cases : sequence of str
    index : int
        0 for the Euclidean error, 1 for |z|.
    key : str
        The matching metric of ``summary``.

    Returns
    -------
    list of (str, str, float, float)
    """
    rows = []
    for case in cases:
        for law, values in paper[case].items():
            if (law in summary[case] and isinstance(values, tuple) and values[index] is not None
                    and summary[case][law][key] is not None):
                rows.append((case, law, summary[case][law][key], values[index]))
    return rows


def horizontal_against_paper(summary: Mapping, paper: Mapping, cases: Sequence[str]) -> str:
    """The report's sentences on our Euclidean and |z| errors beside the paper's.

    Parameters
    ----------
    summary, paper, cases
        As for :func:`against_paper`.

    Returns
    -------
    str
        Which cases have lower Euclidean errors than the paper's for every law it reports (with
        the reason, when any does), where ours are not lower, and how far our |z| errors lie from
        the paper's.
    """
    rows = against_paper(summary, paper, cases, 0, EUCLIDEAN)
    by_case = {c: [r for r in rows if r[0] == c] for c in cases}
    lower = [c for c, rs in by_case.items() if rs and all(r[2] < r[3] for r in rs)]
    laws = listing([label(law) for law in dict.fromkeys(r[1] for r in rows)])
    sentences = []
    if lower:
        sentences.append(
            f"Euclidean errors of {listing(lower)} are lower than the paper's for every law it "
            f"reports ({laws}): the simulated vehicle has a perfect attitude loop model, no frame "
            "vibration and no unmodelled aerodynamics, so its horizontal tracking is better than "
            "the real one's.")
    elif rows:
        sentences.append(f"In no case are our Euclidean errors lower than the paper's for every "
                         f"law it reports ({laws}).")
    not_lower = [r for r in rows if r[2] >= r[3]]
    if not_lower:
        sentences.append(f"Ours {'is' if len(not_lower) == 1 else 'are'} not lower than the "
                         "paper's for " + listing(
                             [f"{label(law)} in {case} ({ours:.4f} m against {theirs:.4f} m)"
                              for case, law, ours, theirs in not_lower]) + ".")
    z = against_paper(summary, paper, cases, 1, ABS_Z)
    if z:
        changes = [-percent_below(ours, theirs) for _, _, ours, theirs in z]
        sentences.append(f"The mean |z| errors, which the modelled disturbances drive, are "
                         f"{relative_span(changes)} the paper's.")
    return " ".join(sentences)


def ground_effect_sentence(ours: float, theirs: float, thrust_gain_pct: float, height: float) -> str:
    """Case II: our FLC's |z| error against the paper's, and what ground effect is modelled.

    Parameters
    ----------
    ours, theirs : float
        Our and the paper's FLC mean |z| error in Case II (m).
    thrust_gain_pct : float
        The modelled thrust gain at the lowest point of the flight (%).
    height : float
        The rotors' height above the ground there (m).

    Returns
    -------
    str
        The reason (the only vertical disturbance modelled) is given as a reason only when our
        error is the lower.
    """
    model = (f"the only vertical disturbance modelled is the Cheeseman-Bennett ground effect "
             f"(+{thrust_gain_pct:.1f} % thrust at {height:g} m)")
    if ours < theirs:
        return (f"Case II: our FLC's |z| error ({ours:.4f} m) is lower than the paper's "
                f"({theirs:.4f} m) because {model}; the real vehicle also meets ground-induced "
                "turbulence and recirculation.")
    return (f"Case II: our FLC's |z| error ({ours:.4f} m) is not lower than the paper's "
            f"({theirs:.4f} m), although {model}.")


def baselines_sentence(summary: Mapping, paper: Mapping, cases: Sequence[str],
                       laws: Sequence[str], observer_bandwidth: str) -> str:
    """The laws the paper does not fly, and how DOB-FLC fares against SL-FLC.

    Parameters
    ----------
    summary, paper, cases
        As for :func:`against_paper`.
    laws : sequence of str
        The laws flown.
    observer_bandwidth : str
        DOB-FLC's observer bandwidth as printed, e.g. '2 /s'.

    Returns
    -------
    str
        Calls DOB-FLC a strong baseline only when its mean Euclidean error is lower than
        SL-FLC's in every case.
    """
    absent = [label(law) for law in laws if all(law not in paper[c] for c in cases)]
    comparison, always = head_to_head(summary, cases, "dob_flc", "sl_flc",
                                      note=f"observer bandwidth {observer_bandwidth}")
    tail = (": an observer that needs no learning of gains is a strong baseline for slowly "
            "varying disturbances." if always else ".")
    intro = (f"{listing(absent)} {'is' if len(absent) == 1 else 'are'} not in the paper. "
             if absent else "")
    return f"{intro}With the paper's gains, {comparison}{tail}"


def second_order_pid_sentence(s: Mapping, labels: Mapping[str, str]) -> str:
    """Section IV: SL-FLC's RMS deviation from NCP against its equivalent PID's (and the others').

    Parameters
    ----------
    s : mapping
        The second-order summary: controller -> {'rms_deviation_from_ncp', ...}.
    labels : mapping
        controller -> label.

    Returns
    -------
    str
        Empty when either law is missing.
    """
    if "sl_flc" not in s or "pid_equivalent" not in s:
        return ""
    sl, pid = s["sl_flc"]["rms_deviation_from_ncp"], s["pid_equivalent"]["rms_deviation_from_ncp"]
    verb = "lowers" if sl < pid else "does not lower"
    closer = [labels[k] for k, v in s.items() if k not in ("ncp", "sl_flc")
              and v["rms_deviation_from_ncp"] < sl]
    text = (f"Against its equivalent PID, SL-FLC's learning {verb} the RMS deviation from NCP "
            f"({sl:.3f} against {pid:.3f}, {percent_below(sl, pid):+.1f} % below).")
    if closer:
        text += f" Closer to NCP than SL-FLC: {listing(closer)}."
    return text


def learning_against_pid(summary: Mapping, cases: Sequence[str], tie_pct: float = 1.0,
                         growth: Mapping | None = None) -> str:
    """Where SL-FLC's learning beats its own equivalent PID (``pid_equivalent``), from the numbers.

    Parameters
    ----------
    summary, cases
        As for :func:`lowest`; each case must hold 'sl_flc' and 'pid_equivalent'.
    tie_pct : float
        A difference of less than this (% of the PID's error) is called a tie.
    growth : mapping, optional
        ``stats_growth_m`` of the statistics (campaign -> law -> growth), to compare too.

    Returns
    -------
    str
        E.g. "Against its own equivalent PID (...): case_I Euclidean 0.02156 m against 0.02156 m
        (SL-FLC +2.0e-07 m, +0.001 %); ... SL-FLC's learning lowers the error by at least 1 % in
        no case; ...".
    """
    parts, wins, losses, ties = [], [], [], []
    for case in cases:
        sl, pid = summary[case]["sl_flc"], summary[case]["pid_equivalent"]
        for key, name in ((EUCLIDEAN, "Euclidean"), (ABS_Z, "|z|")):
            label_ = f"{case} ({name})"
            if over_seeds(summary, case):
                c = summary[case]["paired"]["sl_flc"]["pid_equivalent"][key]
                parts.append(f"{case} {name} {_pid_difference(sl, pid, key, c)}")
                verdict = c["verdict"]
                (wins if verdict == "lower" else losses if verdict == "higher" else ties).append(label_)
                continue
            pct = percent_below(sl[key], pid[key])
            same = abs(sl[key] - pid[key]) <= 1e-12
            parts.append(f"{case} {name} {sl[key]:.5f} m against {pid[key]:.5f} m ("
                         + ("identical to rounding: the learning of the gains changed nothing"
                            if same else f"SL-FLC {sl[key] - pid[key]:+.1e} m, {-pct:+.3f} %")
                         + ")")
            (wins if pct >= tie_pct else losses if pct <= -tie_pct else ties).append(label_)
    if cases and over_seeds(summary, cases[0]):
        text = ("Against its own equivalent PID (SL-FLC's eq. 29 gains at k(0), the same d_hat(0), "
                "anti-windup and limits, i.e. SL-FLC without the learning of its gains), over the "
                "seeds: " + "; ".join(parts) + ". ")
        text += (f"SL-FLC's learning lowers the error in {listing(wins) if wins else 'no case'}; "
                 f"it raises it in {listing(losses) if losses else 'no case'}; in "
                 f"{listing(ties) if ties else 'no case'} the two are the same or "
                 "indistinguishable over these seeds.")
        return text + _growth_clause(growth)
    text = ("Against its own equivalent PID (SL-FLC's eq. 29 gains at k(0), the same d_hat(0), "
            "anti-windup and limits, i.e. SL-FLC without the learning of its gains): "
            + "; ".join(parts) + ". ")
    text += (f"SL-FLC's learning lowers the error by at least {tie_pct:g} % in "
             f"{listing(wins) if wins else 'no case'}; it raises it by at least {tie_pct:g} % in "
             f"{listing(losses) if losses else 'no case'}; "
             f"{listing(ties) if ties else 'no case'} {'is' if len(ties) == 1 else 'are'} within "
             f"{tie_pct:g} %.")
    return text + _growth_clause(growth)


def _pid_difference(sl: Mapping, pid: Mapping, key: str, c: Mapping) -> str:
    """'0.02156 m against 0.02156 m (SL-FLC minus PID +2.0e-07 m [...]: the same)'."""
    d = c["difference"]
    if d["ci95"] is None:
        return f"{sl[key]:.5f} m against {pid[key]:.5f} m (too few seeds to compare)"
    lo, hi = d["ci95"]
    words = {"the_same": "the same, to the errors' resolution", "indistinguishable": "indistinguishable",
             "lower": "lower", "higher": "higher"}
    return (f"{sl[key]:.5f} m against {pid[key]:.5f} m (SL-FLC minus PID {d['mean']:+.1e} m "
            f"[{lo:+.1e}, {hi:+.1e}]: {words.get(c['verdict'], c['verdict'])})")


def _growth_clause(growth: Mapping | None) -> str:
    if not growth:
        return ""
    rows = [f"{study} {g['sl_flc']:.4f} m against {g['pid_equivalent']:.4f} m"
            for study, g in growth.items() if "sl_flc" in g and "pid_equivalent" in g]
    return (" In the statistics the growth of the median error from the lowest to the "
            "highest level is " + listing(rows) + " (SL-FLC against the PID).") if rows else ""


# ---- SL-FLC's learning -----------------------------------------------------------------------

def learning(r: Response, dead_zone_position: Sequence[float],
             dead_zone_velocity: Sequence[float]) -> dict:
    """How much an SL-FLC flight learnt, and how often its errors left the dead zone.

    Parameters
    ----------
    r : Response
        A flight of the simulated tricopter (states x..vz, references x_ref..vz_ref, six gains and
        three disturbance estimates).
    dead_zone_position, dead_zone_velocity : sequence of float
        The dead zone of each axis (m, m/s), as in the scenario's ``controller`` section.

    Returns
    -------
    dict
        ``gain`` and ``gain_change_pct`` (the gain that moved most from its initial value, in % of
        it), ``d_hat`` and ``d_hat_change`` (the estimate that moved most, m/s^2), and
        ``position_outside_pct`` / ``velocity_outside_pct``: the share of samples (%) in which the
        true position / velocity error of any axis exceeded its dead zone.
    """
    k = r.gains
    change = np.abs(k - k[:, :1]).max(axis=1) / np.abs(k[:, 0]) * 100.0
    d = r.disturbance_estimate
    d_change = np.abs(d - d[:, :1]).max(axis=1)
    axes = ("x", "y", "z")
    position = np.vstack([np.abs(r.signal(f"{a}_ref") - r.state(a)) for a in axes])
    velocity = np.vstack([np.abs(r.signal(f"v{a}_ref") - r.state(f"v{a}")) for a in axes])
    outside = lambda e, zone: float(100.0 * (e > np.asarray(zone)[:, None]).any(axis=0).mean())
    return {
        "gain": r.gain_names[int(change.argmax())], "gain_change_pct": float(change.max()),
        "d_hat": r.disturbance_names[int(d_change.argmax())], "d_hat_change": float(d_change.max()),
        "position_outside_pct": outside(position, dead_zone_position),
        "velocity_outside_pct": outside(velocity, dead_zone_velocity),
    }


def learning_sentence(facts: Mapping[str, Mapping], dead_zone_position: str,
                      dead_zone_velocity: str) -> str:
    """The report's sentence on SL-FLC's gains, its dead zone and its disturbance estimates.

    Parameters
    ----------
    facts : mapping
        case -> :func:`learning` of that case's SL-FLC flight.
    dead_zone_position, dead_zone_velocity : str
        The dead zone as printed, e.g. '0.15-0.2 m' and '0.07 m/s'.

    Returns
    -------
    str
        Says the gains "hardly change" only below :data:`HARDLY_CHANGE_PCT`, and that d_hat
        carries the learning only then and when an estimate moved more than
        :data:`D_HAT_MOVES`.
    """
    def most(key):
        case = max(facts, key=lambda c: facts[c][key])
        return case, facts[case]

    gain_case, g = most("gain_change_pct")
    hardly = g["gain_change_pct"] < HARDLY_CHANGE_PCT
    verb = "hardly change" if hardly else "change"
    pos_case, p = most("position_outside_pct")
    vel_case, v = most("velocity_outside_pct")
    d_case, d = most("d_hat_change")
    text = (f"SL-FLC's gains {verb} here (at most {g['gain_change_pct']:.2f} % of their initial "
            f"value, {g['gain']} in {gain_case}; the paper's grow, k_w with each drop). With the "
            f"authors' dead zone ({dead_zone_position}, {dead_zone_velocity}, Remark 6) its true "
            f"position errors leave it in at most {p['position_outside_pct']:.1f} % of a case's "
            f"samples ({pos_case}) and its velocity errors in up to "
            f"{v['velocity_outside_pct']:.1f} % ({vel_case}); its disturbance estimates move by up "
            f"to {d['d_hat_change']:.2f} m/s^2 ({d['d_hat']} in {d_case})")
    carried = hardly and d["d_hat_change"] > D_HAT_MOVES
    return text + (", so the learning is carried by d_hat." if carried else ".")


# ---- Section IV and the statistics ----------------------------------------------------------

def second_order_sentence(second_order: Mapping, labels: Mapping[str, str]) -> str:
    """Which of the disturbed laws of Section IV stays closest to NCP's response.

    Parameters
    ----------
    second_order : mapping
        summary.json's ``second_order``: controller -> {'rms_deviation_from_ncp': ...}.
    labels : mapping
        controller -> printed name.

    Returns
    -------
    str
        Empty when there is no law but NCP.
    """
    laws = sorted((n for n in second_order if n != "ncp"),
                  key=lambda n: second_order[n]["rms_deviation_from_ncp"])
    if not laws:
        return ""
    rms = lambda n: second_order[n]["rms_deviation_from_ncp"]
    others = listing([f"{labels[n]}'s {rms(n):.4f}" for n in laws[1:]])
    against = f" against {others}" if others else ""
    return (f"Of the disturbed laws, {labels[laws[0]]}'s x1 stays closest to NCP's "
            f"(RMS deviation {rms(laws[0]):.4f}{against}).")


def growth_sentence(growth: Mapping[str, Mapping[str, float]], paired: Mapping | None = None,
                    a: str = "sl_flc", b: str = "flc") -> str:
    """The statistics: whether law ``a``'s error grows less than law ``b``'s, and whose least.

    Parameters
    ----------
    growth : mapping
        summary.json's ``stats_growth_m``: campaign -> law -> growth (m).
    paired : mapping, optional
        summary.json's ``stats_growth_paired``: campaign -> {"sl_flc_vs_flc", "least_vs_next"}
        -> the bootstrap comparison (``slflc.report.statistics.growth_comparison``). With it
        "grows less" and "the least" are said only where the comparison's interval excludes
        zero; without it, from the medians alone.
    a, b : str
        The laws compared (SL-FLC and FLC, as in the paper).

    Returns
    -------
    str
    """
    campaigns = list(growth)

    def verdict(c, key, fallback):
        comparison = (paired or {}).get(c, {}).get(key)
        return comparison["verdict"] if comparison else fallback

    less = [c for c in campaigns
            if verdict(c, "sl_flc_vs_flc", "lower" if growth[c][a] < growth[c][b] else "higher") == "lower"]
    numbers = listing([f"{growth[c][a]:.4f} m against {growth[c][b]:.4f} m ({c})" for c in campaigns])
    if len(less) == len(campaigns):
        first = f"Here {label(a)}'s grows less than {label(b)}'s in {every(len(campaigns), 'campaign')}"
    elif not less:
        first = f"Here {label(a)}'s does not grow less than {label(b)}'s in any campaign"
    else:
        rest = [c for c in campaigns if c not in less]
        first = f"Here {label(a)}'s grows less than {label(b)}'s in {listing(less)} but not in {listing(rest)}"
    if paired:
        first += " (said where the 95 % bootstrap interval of the difference excludes zero)"
    least = {c: min(growth[c], key=growth[c].get) for c in campaigns}
    if len(set(least.values())) == 1:
        second = f"the least growth is {label(least[campaigns[0]])}'s in {every(len(campaigns), 'campaign')}"
    else:
        second = "the least growth is " + listing([f"{label(law)}'s in {c}" for c, law in least.items()])
    unseparated = [c for c in campaigns if verdict(c, "least_vs_next", "lower") != "lower"]
    if unseparated:
        second += (", not distinguishable from the next least ("
                   + listing([f"{label(paired[c]['least_vs_next']['b'])}'s in {c}" for c in unseparated])
                   + ") over these runs")
    return f"{first}: {numbers}; {second}."


# ---- the learning study ------------------------------------------------------------------------

def pid_equivalence_sentence() -> str:
    """The algebra of the frozen-gain equivalence (a derivation, not a measurement)."""
    return ("With its gains frozen, SL-FLC is a PID on each axis: integrating eq. 19 gives "
            "d_hat = -alpha_d (e2 + k2_des e1 + k1_des integral(e1)) + const, so eq. 10 becomes "
            "u_b = b2 e1 + b1 e2 + b3 integral(e1) with b1, b2, b3 of eq. 29 (`slflc analyze` "
            "prints them per axis); eq. 30 is the Routh condition of that PID on a double "
            "integrator, a continuous-time check of a loop that is sampled.")


def _boundary(value) -> str:
    return "none" if value is None else f"{value:.2f}"


def alpha_d_sentence(sweep: Sequence[Mapping], bounds: Mapping) -> str:
    """Remark 12 from the sweep: the best alpha_d, where the trajectory was lost, and where each
    stability check puts the boundary."""
    held = [row for row in sweep if not row["lost"]] or list(sweep)
    best = min(held, key=lambda row: row["mean_euclidean_error_m"])
    rate = bounds.get("paper_alpha_d", 0.4)
    paper = min(sweep, key=lambda row: abs(row["alpha_d"] - rate))
    lost = [row["alpha_d"] for row in sweep if row["lost"]]
    seeds = f" (means over {best['seeds']} seeds)" if best.get("seeds", 1) > 1 else ""
    text = (f"Of the rates that hold the trajectory, Case III flies best at alpha_d = "
            f"{best['alpha_d']:g} on all axes{seeds}: {row_interval(best)} against {row_interval(paper)} at "
            f"the paper's {paper['alpha_d']:g}, eq. 56. ")
    if lost:
        first = next(row for row in sweep if row["lost"])
        on = (f" (on {first['lost_seeds']} of {first['seeds']} seeds there)"
              if first.get("seeds", 1) > 1 else "")
        text += f"From alpha_d = {min(lost):g} the vehicle loses the trajectory{on}. "
    else:
        text += "No rate of the sweep loses the trajectory. "
    axis = lambda key: f" ({bounds[key + '_axis']} axis)" if bounds.get(key + "_axis") else ""  # noqa: E731
    text += (f"The boundaries of the checks (the lowest over the axes): eq. 30 "
             f"{_boundary(bounds.get('eq30'))}, the sampled loop on the double integrator "
             f"{_boundary(bounds.get('sampled'))}{axis('sampled')}, the sampled loop with the "
             f"vehicle's response identified on the simulated vehicle (a delay, a second-order "
             f"lag and drag) {_boundary(bounds.get('sampled_with_response'))}"
             f"{axis('sampled_with_response')}")
    observed, lagged = bounds.get("observed"), bounds.get("sampled_with_response")
    if observed is not None and lagged is not None:
        text += (f"; it puts the boundary at {lagged / observed:.2f} times the first rate of the "
                 "sweep that lost the trajectory" +
                 (" (above it: optimistic)" if lagged > observed else "") + ".")
    else:
        text += "."
    return text


def noise_sentence(rows: Sequence[Mapping]) -> str:
    """Gain growth against motion-capture noise, from the noise sweep."""
    first, last = rows[0], rows[-1]
    grow = lambda row: max(abs(row[k]) for k in row if k.startswith("growth_"))  # noqa: E731
    seeds = f" (means over {first['seeds']} seeds)" if first.get("seeds", 1) > 1 else ""
    return (f"Measurement noise moves the velocity gains{seeds}: in Case I the largest gain change "
            f"over the flight is {grow(first):.3f} with {1000 * first['position_noise_m']:.1f} mm of "
            f"motion-capture noise and {grow(last):.3f} with {1000 * last['position_noise_m']:.1f} mm "
            f"(the backward-difference e2' correlates with the current e2 sample), while the mean "
            f"error goes from {row_interval(first)} to {row_interval(last)}.")


def long_flight_sentence(flights: Mapping[str, Mapping]) -> str:
    """An hour of Case III with the paper's learning and the robust preset."""
    paper, robust = flights["paper"], flights["robust"]
    minutes = paper["duration_s"] / 60
    return (f"Over {minutes:.0f} minutes of Case III the paper's learning drifts: its largest gain "
            f"change is {paper['largest_gain_change']:.3f} (k_u {paper['initial_gains'][3]:.3f} -> "
            f"{paper['final_gains'][3]:.3f}), a property of eq. 17, which has no leakage. The robust "
            f"preset (projection onto [k(0)/2, 2 k_des], leakage 0.01/s) keeps it to "
            f"{robust['largest_gain_change']:.3f}, at a mean error of "
            f"{robust['mean_euclidean_error_m']:.4f} m against {paper['mean_euclidean_error_m']:.4f} m.")


def improvement(entry: Mapping, measure: str, need: float) -> tuple[float, str, str]:
    """SL-FLC's improvement over FLC in one case (``entry``: law -> metrics, with
    ``improvement_pct``, and over seeds ``improvement_interval``): its value, its interval as
    printed (' [80.1, 84.0]', or '' for one flight) and whether it meets ``need`` (%): over
    seeds by the whole interval (:func:`slflc.report.statistics.threshold_verdict`)."""
    got = entry["improvement_pct"][measure]
    ranged = entry.get("improvement_interval", {}).get(measure)
    if ranged is None:
        return got, "", "met" if got >= need else "not met"
    ci = ranged["ci95"]
    text = "" if ci is None else f" [{ci[0]:.1f}, {ci[1]:.1f}]"
    return got, text, statistics.threshold_verdict(ranged, need)


def airframe_sentence(tricopter: Mapping, airframe: Mapping, cases: Sequence[str],
                      required: Mapping[str, tuple], name: str) -> str:
    """What carries over from the tricopter to another airframe: SL-FLC's improvement over FLC
    in each case's measure on both, and whether the paper's threshold still holds.

    Parameters
    ----------
    tricopter, airframe : mapping
        case -> law -> metrics (with ``improvement_pct``), for the tricopter and the other one.
    cases : sequence of str
    required : mapping
        case -> (measure, at least %, ...), as the report's REQUIRED_IMPROVEMENT.
    name : str
        The other airframe's name in the sentence.

    Returns
    -------
    str
    """
    parts, met = [], 0
    for case in cases:
        measure, need = required[case][0], required[case][1]
        theirs, theirs_ci, verdict = improvement(airframe[case], measure, need)
        ours = improvement(tricopter[case], measure, need) if case in tricopter else None
        met += verdict == "met"
        word = "z" if measure == "mean_abs_z_error" else "Euclidean"
        parts.append(f"{theirs:.1f} %{theirs_ci} ({word}) in {case}"
                     + ("" if ours is None else f" against {ours[0]:.1f} %{ours[1]} on the tricopter"))
    seeds = " (the whole interval over the seeds above it)" if cases and over_seeds(airframe, cases[0]) else ""
    verdict = ("meets the paper's threshold in " + every(len(cases)) + seeds if met == len(cases)
               else f"meets the paper's threshold in {met} of {len(cases)} cases{seeds}")
    return (f"On the {name}, SL-FLC improves on FLC by {listing(parts)}; it {verdict}.")


def airframes_agree_sentence(airframes: Mapping, cases: Sequence[str], laws: Sequence[str]) -> str:
    """How far apart the other airframes' errors are, at most, over every case and law.

    Parameters
    ----------
    airframes : mapping
        airframe -> case -> law -> metrics.
    cases, laws : sequence of str

    Returns
    -------
    str
    """
    names = list(airframes)
    worst, where = 0.0, None
    for case in cases:
        for law in laws:
            values = [airframes[a][case][law][EUCLIDEAN] for a in names]
            spread = 100.0 * (max(values) - min(values)) / min(values)
            if spread > worst:
                worst, where = spread, (case, law)
    at = "" if where is None else f" ({label(where[1])} in {where[0]})"
    return (f"The {listing(names)} errors differ by at most {worst:.1f} %{at}: with the same mass, "
            "drag and trim errors the position loop sees the same translational dynamics, and "
            "both attitude loops are far faster than it.")


#: A calibrated FLC figure within this fraction of the paper's counts as reached.
REACHED = 0.15


def _sl_flc_predictions(cal: Mapping, paper: Mapping, cases: Sequence[str]) -> list[str]:
    """SL-FLC's calibrated errors (with their intervals over seeds) beside the paper's, a case each."""
    predictions = []
    for case in cases:
        theirs = paper[case].get("sl_flc")
        if not theirs:
            continue
        parts = []
        for i, (key, word) in enumerate(((EUCLIDEAN, "Euclidean"), (ABS_Z, "|z|"))):
            if theirs[i] is not None:
                entry = cal[case]["sl_flc"]
                ours = entry[key]
                if ours is None:
                    parts.append(f"{word}: no flight completed, against {theirs[i]:.4f} m")
                    continue
                shown = _interval(entry["stats"][key]) if "stats" in entry else f"{ours:.4f} m"
                parts.append(f"{word} {shown} against {theirs[i]:.4f} m "
                             f"({100.0 * (ours - theirs[i]) / theirs[i]:+.0f} %)")
        predictions.append(f"{case} {listing(parts)}")
    return predictions


def calibration_sentences(cal: Mapping, paper: Mapping, cases: Sequence[str],
                          required: Mapping[str, tuple]) -> list[str]:
    """What the calibration reached and what its predictions say, from the numbers.

    Parameters
    ----------
    cal : mapping
        The summary's ``calibrated`` object: case -> law -> metrics (with ``improvement_pct``).
    paper : mapping
        case -> law -> (mean Euclidean, mean |z|) and the improvement keys (experiments.PAPER).
    cases : sequence of str
    required : mapping
        case -> (measure, at least %, the paper's key).

    Returns
    -------
    list of str
    """
    reached, missed = [], []
    for case in cases:
        for i, (key, word) in enumerate(((EUCLIDEAN, "Euclidean"), (ABS_Z, "|z|"))):
            theirs = paper[case]["flc"][i]
            if theirs is None:
                continue
            ours = cal[case]["flc"][key]
            if ours is None:  # no flight completed: nothing reached
                missed.append(f"{case} {word} (no flight completed) against {theirs:.4f} m")
                continue
            off = 100.0 * (ours - theirs) / theirs
            text = f"{case} {word} {ours:.4f} m against {theirs:.4f} m ({off:+.0f} %)"
            (reached if abs(off) <= 100 * REACHED else missed).append(text)
    out = []
    if reached:
        out.append(f"The fit brings FLC within {100 * REACHED:.0f} % of the paper in "
                   f"{listing(reached)}.")
    if missed:
        out.append(f"It could not reach {listing(missed)}: no combination of the fitted "
                   "dynamics gives these while keeping the other figures, within the searched "
                   "ranges.")
    predictions = _sl_flc_predictions(cal, paper, cases)
    if predictions:
        out.append("SL-FLC predicted on the calibrated vehicle: " + "; ".join(predictions) + ".")
    improvements = []
    for case in cases:
        measure, need, key = required[case][:3]
        got, ci, verdict = improvement(cal[case], measure, need)
        improvements.append(f"{got:.1f} %{ci} in {case} (paper {paper[case][key]:.1f} %, required "
                            f"{need:.0f} %: {verdict})")
    out.append("SL-FLC's improvement over FLC there: " + listing(improvements) + ".")
    return out


def remark12_sentence(sweeps: Mapping[str, Sequence[Mapping]], reference: float = 0.4,
                      factor: float = 2.0) -> str:
    """Where d_hat's high-frequency oscillation first reaches ``factor`` times its value at
    alpha_d = ``reference``, on each vehicle (Remark 12: above 0.5 on the real one).

    Parameters
    ----------
    sweeps : mapping
        vehicle model -> rows of (alpha_d, d_hat_oscillation, ...), as calibration.remark12_sweep.
    reference, factor : float

    Returns
    -------
    str
    """
    parts = []
    for model, rows in sweeps.items():
        base = next((r["d_hat_oscillation"] for r in rows if r["alpha_d"] == reference), None)
        if not base:
            continue
        first = next((r["alpha_d"] for r in rows
                      if r["alpha_d"] > reference and r["d_hat_oscillation"] >= factor * base), None)
        # over seeds, a rate's interval may straddle the line: say where it first clears it
        cleared = next((r["alpha_d"] for r in rows if r["alpha_d"] > reference and
                        (r.get("d_hat_oscillation_ci95") or [r["d_hat_oscillation"]])[0] >= factor * base), None)
        straddles = [r["alpha_d"] for r in rows if r["alpha_d"] > reference and r.get("d_hat_oscillation_ci95")
                     and r["d_hat_oscillation_ci95"][0] < factor * base <= r["d_hat_oscillation_ci95"][1]]
        top = rows[-1]
        text = (f"from alpha_d = {first:g}" if first is not None else
                f"nowhere up to alpha_d = {top['alpha_d']:g} ({top['d_hat_oscillation'] / base:.1f} times)")
        if cleared is not None and cleared != first:
            text += f" (its interval clears it from {cleared:g})"
        if straddles:
            text += f" (at {listing([f'{a:g}' for a in straddles])} the interval straddles it)"
        parts.append(f"on the {model} vehicle " + text)
    seeds = next((rows[0].get("seeds") for rows in sweeps.values() if rows), None)
    over = f" (means over {seeds} seeds)" if seeds and seeds > 1 else ""
    sentence = ("Remark 12 (the paper saw d_hat oscillate at high frequency for alpha_d above 0.5): "
                f"d_hat's high-frequency part{over} reaches {factor:g} times its value at alpha_d = "
                f"{reference:g} {listing(parts)}.")
    bases = {model: next((r["d_hat_oscillation"] for r in rows if r["alpha_d"] == reference), None)
             for model, rows in sweeps.items()}
    if bases.get("ideal") and bases.get("calibrated"):
        sentence += (f" At alpha_d = {reference:g} itself the calibrated vehicle's d_hat oscillates "
                     f"{bases['calibrated'] / bases['ideal']:.1f} times as much as the idealised "
                     f"one's ({bases['calibrated']:.3f} against {bases['ideal']:.3f} m/s^2 RMS).")
    return sentence


def _interval(stat: Mapping, digits: int = 4, unit: str = "m") -> str:
    """'0.0216 m [0.0211, 0.0221]' (or without the interval for fewer than two flights)."""
    if stat["mean"] is None:
        return "none completed"
    if stat.get("ci95") is None:
        return f"{stat['mean']:.{digits}f} {unit} (one flight)"
    lo, hi = stat["ci95"]
    return f"{stat['mean']:.{digits}f} {unit} [{lo:.{digits}f}, {hi:.{digits}f}]"


def remark12_cells(row: Mapping) -> list[str]:
    """A Remark 12 row's mean error (completed flights) and d_hat oscillation, each with its
    interval over the seeds, as :func:`_interval`; the failures counted apart."""
    error = _interval({"mean": row["mean_euclidean_error_m"], "ci95": row.get("mean_euclidean_error_ci95")})
    if row.get("failed"):
        error += f" ({row['failed']} of {row['seeds']} failed)"
    return [error, _interval({"mean": row["d_hat_oscillation"], "ci95": row.get("d_hat_oscillation_ci95")},
                             3, "m/s^2")]


def row_interval(row: Mapping) -> str:
    """A sweep row's mean Euclidean error with its interval (``ci95``), as :func:`_interval`."""
    return _interval({"mean": row["mean_euclidean_error_m"], "ci95": row.get("ci95")})


def seed_comparison_sentence(case: str, reference: str, law: str, comparison: Mapping,
                             stats: Mapping, measure: str = EUCLIDEAN) -> str:
    """SL-FLC against ``law`` in ``case`` over the seeds, worded by the paired difference's 95 %
    interval: "lower" or "higher" only when it excludes zero, "indistinguishable" otherwise."""
    c = comparison[measure]
    word = "Euclidean" if measure == EUCLIDEAN else "|z|"
    a, b = stats[reference][measure], stats[law][measure]
    head = (f"{case}, mean {word} error: {label(reference)} {_interval(a)}, {label(law)} "
            f"{_interval(b)}")
    d = c["difference"]
    if c["pairs"] < 2 or d["ci95"] is None:
        return head + f"; too few seeds that both completed ({c['pairs']}) to compare them."
    lo, hi = d["ci95"]
    f = ".4f" if max(abs(lo), abs(hi)) >= 1e-3 else ".1e"  # a difference below 1 mm: its digits
    diff = (f"{d['mean']:+{f}} m [{lo:+{f}}, {hi:+{f}}] on the {c['pairs']} seeds both "
            "completed")
    if c["verdict"] == "the_same":
        return (head + f"; {label(reference)} minus {label(law)}, {diff}, lies within "
                f"{statistics.RESOLUTION_M * 1000:g} mm of zero: the same, to the resolution of "
                "these errors.")
    if c["verdict"] == "indistinguishable":
        overlap = ("the laws' own intervals overlap too" if c["intervals_overlap"]
                   else "though the laws' own intervals do not overlap")
        return (head + f"; {label(reference)} minus {label(law)}, {diff}, includes zero: "
                f"indistinguishable over these seeds ({overlap}).")
    return (head + f"; {label(reference)} minus {label(law)}: {diff}, so {label(reference)} is "
            f"{c['verdict']}.")


def failures_sentence(stats_by_case: Mapping, laws: Sequence[str], seeds: int) -> str:
    """Which laws failed (crashed, diverged) on how many of the seeds, and how."""
    parts = []
    for law in laws:
        failed = {case: s["laws"][law] for case, s in stats_by_case.items()
                  if law in s["laws"] and s["laws"][law]["failed"]}
        if failed:
            how = "; ".join(f"{case} {s['failed']} of {s['seeds']} ("
                            + ", ".join(f"{n} {why}" for why, n in s["failures"].items()) + ")"
                            for case, s in failed.items())
            parts.append(f"{label(law)}: {how}")
    if not parts:
        return f"Every law completed every case on all {seeds} seeds."
    return ("Failures, counted apart from the errors (which are over the completed flights "
            "only): " + ". ".join(parts) + ".")
