"""Cases I-III over seeds: every law flies each case on SEEDS (the noise, the turbulence), on the
idealised vehicle and on the calibrated one, so that the report's comparisons carry 95 %
intervals and failure counts (:mod:`slflc.report.statistics`) instead of one seed's numbers."""

from __future__ import annotations

from slflc.paper import baselines, case_studies
from slflc.report import statistics
from slflc.scenario.files import parse_scenario
from slflc.sim import flight

#: the seeds every law flies each case on (seed 1 is the cases' own)
SEEDS = tuple(range(1, 11))
VEHICLE_MODELS = ("ideal", "calibrated")
#: what every other law is compared against
REFERENCE = "sl_flc"


#: the gains a law flies: its default ones (the paper's, or the toolkit's for the baselines) and
#: those tuned with the same budget for every law (:mod:`slflc.paper.baselines`)
GAINS = ("default", "tuned")


def scenario(case: str, vehicle_model: str, law: str | None = None, gains: str = "default"):
    """The case on ``vehicle_model``; with ``gains = "tuned"``, ``law``'s shipped tuned keys set."""
    data = case_studies.load_case(case).model_dump(exclude_unset=True)
    data["vehicle_model"] = vehicle_model
    if gains == "tuned":
        data.setdefault("controller", {}).update(baselines.tuned_controller(case, vehicle_model, law))
        data["controllers"] = [law]
    return parse_scenario(data, case)


def jobs(laws) -> list[tuple]:
    """(case, vehicle model, law, seed, gains) of every flight of the study: each law with its
    default gains, and with its tuned ones where they are shipped."""
    out = []
    for model in VEHICLE_MODELS:
        for case in case_studies.CASES:
            for law in laws:
                for gains in GAINS:
                    if gains == "tuned" and baselines.tuned_controller(case, model, law) is None:
                        continue
                    out += [(case, model, law, seed, gains) for seed in SEEDS]
    return out


def fly(case: str, vehicle_model: str, law: str, seed: int, gains: str = "default") -> dict:
    """One flight's row: the case, vehicle model, law, gains, seed, the measures and the exit
    status."""
    return fly_many([(case, vehicle_model, law, seed, gains)])[0]


def fly_many(jobs) -> list[dict]:
    """:func:`fly` for each ``(case, vehicle_model, law, seed, gains)`` of ``jobs``, the flights
    in one call to the core (one thread: a pool's worker flies a batch)."""
    jobs = list(jobs)
    flown = flight.simulate_many([(scenario(c, m, law, g), law, seed) for c, m, law, seed, g in jobs],
                                 threads=1)
    rows = []
    for (case, vehicle_model, law, seed, gains), r in zip(jobs, flown):
        if isinstance(r, Exception):
            raise r
        m = flight.metrics(r)
        rows.append({"case": case, "vehicle_model": vehicle_model, "law": law, "gains": gains,
                     "seed": seed, **{k: m[k] for k in statistics.MEASURES}, "exit_status": r.exit_status})
    return rows


def summarize(rows: list[dict], laws) -> dict:
    """vehicle model -> case -> {"laws": law -> statistics, "against_sl_flc": law -> the paired
    comparison of SL-FLC against it, on each measure}, with the default gains; and the same under
    "tuned_laws" and "tuned_against_sl_flc" for the tuned ones (tuned SL-FLC against each tuned
    law), where flown."""
    out: dict = {"seeds": list(SEEDS), "level": statistics.LEVEL}
    for model in VEHICLE_MODELS:
        by_case = {}
        for case in case_studies.CASES:
            entry = {}
            for gains, prefix in (("default", ""), ("tuned", "tuned_")):
                flights = {law: sorted((r for r in rows if r["vehicle_model"] == model
                                        and r["case"] == case and r["law"] == law
                                        and r.get("gains", "default") == gains),
                                       key=lambda r: r["seed"]) for law in laws}
                flights = {law: f for law, f in flights.items() if f}
                if flights:
                    entry.update(_compared(flights, prefix))
            if entry:
                by_case[case] = entry
        if by_case:
            out[model] = by_case
    return out


def _compared(flights: dict, prefix: str) -> dict:
    return {
        f"{prefix}laws": {law: statistics.law_statistics(f) for law, f in flights.items()},
        f"{prefix}against_{REFERENCE}": {
            law: {m: statistics.paired_comparison(flights[REFERENCE], f, m) for m in statistics.MEASURES}
            for law, f in flights.items() if law != REFERENCE and REFERENCE in flights}}
