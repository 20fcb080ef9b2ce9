"""Cases I-III over seeds: every law flies each case on SEEDS (the noise, the turbulence), on the
idealised vehicle and on the calibrated one, so that the report's comparisons carry 95 %
intervals and failure counts (:mod:`slflc.report.statistics`) instead of one seed's numbers."""

from __future__ import annotations

from slflc.paper import case_studies
from slflc.report import statistics
from slflc.scenario.files import parse_scenario
from slflc.sim import flight

#: the seeds every law flies each case on (seed 1 is the cases' own)
SEEDS = tuple(range(1, 11))
VEHICLE_MODELS = ("ideal", "calibrated")
#: what every other law is compared against
REFERENCE = "sl_flc"


def scenario(case: str, vehicle_model: str):
    data = case_studies.load_case(case).model_dump(exclude_unset=True)
    data["vehicle_model"] = vehicle_model
    return parse_scenario(data, case)


def fly(case: str, vehicle_model: str, law: str, seed: int) -> dict:
    """One flight's row: the case, vehicle model, law, seed, the measures and the exit status."""
    return fly_many([(case, vehicle_model, law, seed)])[0]


def fly_many(jobs) -> list[dict]:
    """:func:`fly` for each ``(case, vehicle_model, law, seed)`` of ``jobs``, the flights in one
    call to the core (one thread: a pool's worker flies a batch)."""
    jobs = list(jobs)
    flown = flight.simulate_many([(scenario(c, m), law, seed) for c, m, law, seed in jobs], threads=1)
    rows = []
    for (case, vehicle_model, law, seed), r in zip(jobs, flown):
        if isinstance(r, Exception):
            raise r
        m = flight.metrics(r)
        rows.append({"case": case, "vehicle_model": vehicle_model, "law": law, "seed": seed,
                     **{k: m[k] for k in statistics.MEASURES}, "exit_status": r.exit_status})
    return rows


def summarize(rows: list[dict], laws) -> dict:
    """vehicle model -> case -> {"laws": law -> statistics, "against_sl_flc": law -> the paired
    comparison of SL-FLC against it, on each measure}."""
    out: dict = {"seeds": list(SEEDS), "level": statistics.LEVEL}
    for model in VEHICLE_MODELS:
        by_case = {}
        for case in case_studies.CASES:
            flights = {law: sorted((r for r in rows if r["vehicle_model"] == model
                                    and r["case"] == case and r["law"] == law),
                                   key=lambda r: r["seed"]) for law in laws}
            if not any(flights.values()):
                continue
            by_case[case] = {
                "laws": {law: statistics.law_statistics(f) for law, f in flights.items()},
                f"against_{REFERENCE}": {
                    law: {m: statistics.paired_comparison(flights[REFERENCE], f, m)
                          for m in statistics.MEASURES}
                    for law, f in flights.items() if law != REFERENCE and REFERENCE in flights}}
        if by_case:
            out[model] = by_case
    return out
