"""Cases I-III over seeds: every law flies each case on SEEDS (the noise, the turbulence), on the
idealised vehicle and on the calibrated one, so that the report's comparisons carry 95 %
intervals and failure counts (:mod:`slflc.report.statistics`) instead of one seed's numbers."""

from __future__ import annotations

from slflc.paper import baselines, case_studies
from slflc.report import statistics
from slflc.scenario.files import parse_scenario, with_airframe
from slflc.sim import flight

#: the seeds every law flies each case on (seed 1 is the cases' own)
SEEDS = tuple(range(1, 11))
VEHICLE_MODELS = ("ideal", "calibrated")
#: what every other law is compared against
REFERENCE = "sl_flc"
#: the airframe of the paper's cases; the airframes study flies the others (ideal vehicle)
TRICOPTER = "tricopter"


#: the gains a law flies: its default ones (the paper's, or the toolkit's for the baselines) and
#: those tuned with the same budget for every law (:mod:`slflc.paper.baselines`)
GAINS = ("default", "tuned")


def scenario(case: str, vehicle_model: str, law: str | None = None, gains: str = "default",
             airframe: str = TRICOPTER):
    """The case on ``vehicle_model``; with ``gains = "tuned"``, ``law``'s shipped tuned keys set;
    on another ``airframe``, its preset in place of the tricopter's (the case's own keys kept)."""
    data = case_studies.load_case(case).model_dump(exclude_unset=True)
    data["vehicle_model"] = vehicle_model
    if gains == "tuned":
        data.setdefault("controller", {}).update(baselines.tuned_controller(case, vehicle_model, law))
        data["controllers"] = [law]
    s = parse_scenario(data, case)
    return s if airframe == TRICOPTER else with_airframe(s, airframe, case)


def jobs(laws) -> list[tuple]:
    """(case, vehicle model, law, seed, gains, airframe) of every flight of the study on the
    tricopter: each law with its default gains, and with its tuned ones where they are shipped."""
    out = []
    for model in VEHICLE_MODELS:
        for case in case_studies.CASES:
            for law in laws:
                for gains in GAINS:
                    if gains == "tuned" and baselines.tuned_controller(case, model, law) is None:
                        continue
                    out += [(case, model, law, seed, gains, TRICOPTER) for seed in SEEDS]
    return out


def airframe_jobs(laws, airframes) -> list[tuple]:
    """The same tuples for the cases on other ``airframes``: the idealised vehicle, every law's
    default gains."""
    return [(case, "ideal", law, seed, "default", airframe) for airframe in airframes
            for case in case_studies.CASES for law in laws for seed in SEEDS]


def fly(case: str, vehicle_model: str, law: str, seed: int, gains: str = "default",
        airframe: str = TRICOPTER) -> dict:
    """One flight's row: the case, vehicle model, law, gains, seed, airframe, the measures and
    the exit status."""
    return fly_many([(case, vehicle_model, law, seed, gains, airframe)])[0]


def fly_many(jobs) -> list[dict]:
    """:func:`fly` for each ``(case, vehicle_model, law, seed, gains, airframe)`` of ``jobs``,
    the flights in one call to the core (one thread: a pool's worker flies a batch)."""
    jobs = list(jobs)
    made = {}  # one scenario per (case, model, law, gains, airframe): the seeds share it
    for c, m, law, _, g, a in jobs:
        if (c, m, law, g, a) not in made:
            made[c, m, law, g, a] = scenario(c, m, law, g, a)
    flown = flight.simulate_many([(made[c, m, law, g, a], law, seed) for c, m, law, seed, g, a in jobs],
                                 threads=1, columns=flight.METRIC_COLUMNS)
    rows = []
    for (case, vehicle_model, law, seed, gains, airframe), r in zip(jobs, flown):
        if isinstance(r, Exception):
            raise r
        m = flight.metrics(r)
        rows.append({"case": case, "vehicle_model": vehicle_model, "law": law, "gains": gains,
                     "seed": seed, "airframe": airframe, **{k: m[k] for k in statistics.MEASURES},
                     "exit_status": r.exit_status})
    return rows


def summarize(rows: list[dict], laws) -> dict:
    """vehicle model -> case -> the comparisons of :func:`compare` with the default gains, and
    the same prefixed "tuned_" for the tuned ones (tuned SL-FLC against each tuned law), where
    flown; the tricopter's flights only."""
    out: dict = {"seeds": list(SEEDS), "level": statistics.LEVEL}
    for model in VEHICLE_MODELS:
        by_case = _by_case([r for r in rows if r["vehicle_model"] == model
                            and r.get("airframe", TRICOPTER) == TRICOPTER], laws)
        if by_case:
            out[model] = by_case
    return out


def summarize_airframes(rows: list[dict], laws, airframes) -> dict:
    """airframe -> case -> :func:`compare` of its flights (idealised vehicle, default gains)."""
    return {a: _by_case([r for r in rows if r["airframe"] == a], laws) for a in airframes}


def _by_case(rows: list[dict], laws) -> dict:
    by_case = {}
    for case in case_studies.CASES:
        entry = {}
        for gains, prefix in (("default", ""), ("tuned", "tuned_")):
            flights = {law: sorted((r for r in rows if r["case"] == case and r["law"] == law
                                    and r.get("gains", "default") == gains),
                                   key=lambda r: r["seed"]) for law in laws}
            flights = {law: f for law, f in flights.items() if f}
            if flights:
                entry.update({f"{prefix}{k}": v for k, v in compare(flights).items()})
        if entry:
            by_case[case] = entry
    return by_case


def compare(flights: dict) -> dict:
    """law -> its flights (rows over the seeds) compared: ``laws`` (each law's statistics),
    ``paired`` (a -> b -> measure -> the paired comparison of a against b, for every two laws;
    ``paired["sl_flc"]``: SL-FLC against each law) and ``improvement_pct`` (measure
    -> the interval of SL-FLC's improvement over FLC, 100 (FLC - SL-FLC) / FLC, on the seeds
    both completed), those that can be formed."""
    paired = {a: {b: {m: statistics.paired_comparison(fa, fb, m) for m in statistics.MEASURES}
                  for b, fb in flights.items() if b != a} for a, fa in flights.items()}
    out = {"laws": {law: statistics.law_statistics(f) for law, f in flights.items()},
           "paired": paired}
    if REFERENCE in flights and "flc" in flights:
        # named as slflc.report.runs.improvement names them: the measure without its unit
        out["improvement_pct"] = {m[:-len("_m")]: statistics.paired_improvement(flights[REFERENCE], flights["flc"], m)
                                  for m in statistics.MEASURES}
    return out


def case_view(entry: dict, prefix: str = "") -> dict:
    """One case of :func:`compare` in the shape the report's sentences read
    (:mod:`slflc.report.prose`): law -> {measure: its mean over the completed flights (None if
    none), ``failed``, ``seeds``, ``stats``}, ``improvement_pct`` (measure -> its mean),
    ``improvement_interval`` and ``paired``, so that they compare by the paired intervals."""
    laws = entry[f"{prefix}laws"]
    view = {law: {**{m: st[m]["mean"] for m in statistics.MEASURES}, "failed": st["failed"],
                  "seeds": st["seeds"], "stats": st} for law, st in laws.items()}
    improvement = entry.get(f"{prefix}improvement_pct")
    if improvement:
        view["improvement_pct"] = {k: v["mean"] for k, v in improvement.items()}
        view["improvement_interval"] = improvement
    view["paired"] = entry[f"{prefix}paired"]
    return view
