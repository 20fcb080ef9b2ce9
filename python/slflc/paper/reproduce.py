"""``slflc reproduce``: Section IV, the three cases and their statistics, with a report.

Simulations and figures run on an embedded Dask LocalCluster over all cores (the campaign
engine's); the statistics (Figs. 8, 9 and 12) are the campaign files shipped in
``slflc/campaigns/``, run by :func:`slflc.experiments.campaign.run_campaign`. A progress bar counts the jobs.
"""

from __future__ import annotations

import itertools
import shutil
import time
from pathlib import Path

from tqdm import tqdm

from slflc import _core
from slflc.experiments import campaign, campaign_flight, campaign_spec
from slflc.sim import flight
from slflc.sim.status import FAILED, flight_exit_code
from slflc.report import plots, prose, runs
from slflc.report.flight_report import Report
from slflc.report.statistics import growth_comparison, growth_interval
from slflc.scenario.schema import LAWS, LAW_LABELS, vehicle_model_preset
from slflc.paper import baselines, calibration, case_studies, learning, second_order, seeds
from slflc.report.summary import machine, save_summary
from slflc.scenario.files import parse_scenario
from slflc.core.storage import replacing

SECTIONS = ("second-order", "cases", "statistics", "learning", "airframes", "calibrated", "seeds")
#: the statistics campaigns (study -> the packaged campaign file)
STATISTICS_CAMPAIGNS = {"mass_drop": "stats_mass_drop.toml", "wind": "stats_wind.toml"}
#: the airframes besides the tricopter that the "airframes" section flies the three cases on
OTHER_AIRFRAMES = tuple(a for a in _core.airframes if a != "tricopter")


# ---- work done in the pool (top-level so that it pickles) ------------------------------------

def _case_scenario(kind: str, case: str):
    """The scenario a section flies ``case`` on: as written ("case") or on the calibrated
    vehicle (vehicle_model = "calibrated")."""
    if kind == "calibrated":
        data = case_studies.load_case(case).model_dump(exclude_unset=True)
        data["vehicle_model"] = "calibrated"
        return parse_scenario(data, case)
    return case_studies.load_case(case)


def _fly_batch(kind: str, jobs: list):
    """A batch of one section's flights, ``(case, law)`` each, flown in one call to the core;
    each flight's (case, law, Response)."""
    scenarios = {job[0]: _case_scenario(kind, job[0]) for job in jobs}
    flown = flight.simulate_many([(scenarios[case], law) for case, law in jobs], threads=1)
    results = []
    for (case, law), r in zip(jobs, flown):
        if isinstance(r, Exception):
            raise r  # as flying it alone would have
        r.info.pop("wall_s", None)  # the flight's own time: no result of it
        results.append((case, law, r))
    return ("batch", kind, None, results)


def _fly_seeds(kind: str, jobs: list):
    """A batch of flights over seeds (:func:`slflc.paper.seeds.fly_many`), in one call to the
    core."""
    return (kind, None, None, seeds.fly_many(jobs))


def _remark12(model: str):
    return ("remark12", model, None, calibration.remark12_sweep(vehicle_model_preset(model)))


def _statistics_row(study: str, row: dict) -> dict:
    """A statistics campaign's row as the statistics' summary reads it."""
    return {"study": study, "level": row["level"], "run": int(row["run"]), "law": row["controller"],
            "mean_euclidean_error_m": row["mean_euclidean_error_m"],
            "steady_state_mean_euclidean_error_m": row["steady_state_mean_euclidean_error_m"],
            "exit_status": row["exit_status"]}


def _plot_case(case: str, flown, out_dir: Path, events: list[float], laws: list[str]):
    """The case's panels from its flights (the result of its :func:`_fly_batch`: passed as a
    future, it stays on the workers instead of going through the client), in law order."""
    by_law = {law: response for _, law, response in flown[3]}
    responses = {law: by_law[law] for law in laws}
    plots.flight_panels(responses, out_dir, title=f"{case}: {case_studies.load_case(case).description}",
                        events=events)
    return ("figures", case, None, None)


def _second_order(out_dir: Path):
    return ("second_order", None, None, second_order.reproduce(out_dir))


def _learning_study(out_dir: Path):
    return ("learning", None, None, learning.run(out_dir))


# ---- orchestration ---------------------------------------------------------------------------

def statistics_campaigns(laws: list[str]) -> dict:
    """study -> the packaged statistics campaign, flown by ``laws``."""
    specs = {}
    for study, name in STATISTICS_CAMPAIGNS.items():
        spec = campaign_spec.packaged_campaign(name)
        spec.controllers = list(laws)
        specs[study] = spec
    return specs


class _Pool:
    """The jobs of `slflc reproduce` on the engine's workers: submitted, collected by kind (each
    section registers its collectors), counted on the bar."""

    def __init__(self, engine, bar, out_dir: Path, laws: list[str]):
        from distributed import as_completed

        self.engine, self.bar, self.out_dir, self.laws = engine, bar, out_dir, laws
        self.pending = as_completed()
        self.handled: set[str] = set()
        self.collectors: dict = {"figures": lambda key, law, value: None}
        self.summary: dict = {}
        self.results_due: set[str] = set()  # the jobs whose results a section writes

    def submit(self, fn, *args, figures: bool = False):
        """Submit ``fn(*args)``; ``figures``: a job that writes figures only (no section waits
        for it)."""
        future = self.engine.client.submit(fn, *args, pure=False)
        self.pending.add(future)
        if not figures:
            self.results_due.add(future.key)
        return future

    def handle_ready(self) -> None:
        """Handle the jobs done so far, without waiting (a case's panels start as soon as its
        flights are in, even while the statistics fly)."""
        for future in self.pending.next_batch(block=False):
            self.handle(future)

    def handle(self, future) -> None:
        if future.key in self.handled:
            return
        self.handled.add(future.key)
        self.results_due.discard(future.key)
        kind, key, law, value = future.result()
        self.bar.update(len(value) if kind in ("seeds", "airframe_seeds", "batch") else 1)
        if kind == "batch":  # a batch of one section's flights (its kind in `key`)
            for flight_key, flight_law, result in value:
                self.collectors[key](flight_key, flight_law, result)
        else:
            self.collectors[kind](key, law, value)


class _Section:
    """One section of `slflc reproduce`: its jobs (how many the bar counts, then submitted), how
    their results are collected, and what it writes into the summary once all are in."""

    def jobs(self, laws: list[str]) -> int:
        return 1

    def submit(self, pool: _Pool) -> None:
        pass

    def write(self, pool: _Pool) -> None:
        pass


class _Single(_Section):
    """A study that is one job whose result is its summary (Section IV, the learning study)."""

    def __init__(self, kind: str, job):
        self.kind, self.job = kind, job

    def submit(self, pool):
        pool.collectors[self.kind] = lambda key, law, value: pool.summary.__setitem__(self.kind, value)
        pool.submit(self.job, pool.out_dir)


class _Cases(_Section):
    """Cases I-III flown by every law (a case's flights one batch), each case's panels as soon
    as its flights are in."""

    kind, figures = "case", ()

    def __init__(self):
        self.responses = {case: {} for case in case_studies.CASES}
        self.futures = {}

    def jobs(self, laws):
        return len(case_studies.CASES) * (len(laws) + 1)

    def submit(self, pool):
        pool.collectors[self.kind] = lambda key, law, value: self.collect(pool, key, law, value)
        for case in case_studies.CASES:
            self.futures[case] = pool.submit(_fly_batch, self.kind, [(case, law) for law in pool.laws])

    def collect(self, pool, case, law, response):
        self.responses[case][law] = response
        if len(self.responses[case]) == len(pool.laws):
            self.responses[case] = {l: self.responses[case][l] for l in pool.laws}
            events = case_studies.load_case(case).disturbances.payload_drops.times
            pool.submit(_plot_case, case, self.futures[case],
                        pool.out_dir.joinpath("figures", *self.figures, case), events, pool.laws,
                        figures=True)

    def wait(self, pool):
        """The cases' flights are short: their panels start before the statistics fly. The jobs
        that finish meanwhile are taken as they come (the bar moves from the first batch)."""
        futures = list(self.futures.values())
        while not all(future.done() for future in futures):
            pool.handle_ready()
            time.sleep(0.05)
        for future in futures:
            pool.handle(future)

    def write(self, pool):
        for case, responses in self.responses.items():
            runs.write_responses(responses, pool.out_dir / "data" / f"{case}.parquet")
            pool.summary[case] = runs.summarize(responses)


class _Calibrated(_Cases):
    """The cases on the calibrated vehicle, and Remark 12's sweep on both vehicle models."""

    kind, figures = "calibrated", ("calibrated",)

    def __init__(self):
        super().__init__()
        self.remark12: dict[str, list] = {}

    def jobs(self, laws):
        return super().jobs(laws) + 2

    def submit(self, pool):
        pool.collectors["remark12"] = lambda key, law, value: self.remark12.__setitem__(key, value)
        for model in ("ideal", "calibrated"):
            pool.submit(_remark12, model)
        super().submit(pool)

    def write(self, pool):
        for case, responses in self.responses.items():
            runs.write_responses(responses, pool.out_dir / "data" / f"calibrated_{case}.parquet")
        pool.summary["calibrated"] = {"unmodelled": vehicle_model_preset("calibrated"),
                                      "remark12": self.remark12,
                                      **{case: runs.summarize(r) for case, r in self.responses.items()}}


class _Seeds(_Section):
    """Flights over the seeds in batches (each batch one call to the core): every law on every
    case on both vehicle models, or (``kind = "airframe_seeds"``) on the other airframes."""

    def __init__(self, laws, kind: str = "seeds"):
        self.kind = kind
        self.jobs_ = (seeds.jobs(laws) if kind == "seeds"
                      else seeds.airframe_jobs(laws, OTHER_AIRFRAMES))
        self.rows: list[dict] = []

    def jobs(self, laws):
        return len(self.jobs_)

    def submit(self, pool):
        pool.collectors[self.kind] = lambda key, law, value: self.rows.extend(value)
        size = campaign_flight.batch_size(len(self.jobs_), pool.engine.n_workers)
        for i in range(0, len(self.jobs_), size):
            pool.submit(_fly_seeds, self.kind, self.jobs_[i:i + size])

    def write(self, pool):
        if self.kind == "seeds":
            pool.summary["seeds"] = seeds.summarize(self.rows, pool.laws)
        else:
            pool.summary["airframes"] = seeds.summarize_airframes(self.rows, pool.laws, OTHER_AIRFRAMES)


class _Statistics(_Section):
    """Figs. 8, 9 and 12: the packaged statistics campaigns, on the same workers as the rest."""

    def __init__(self, laws):
        self.specs = statistics_campaigns(laws)
        self.rows: dict[str, list[dict]] = {"mass_drop": [], "wind": []}

    def jobs(self, laws):
        return sum(campaign_spec.flight_count(spec) for spec in self.specs.values())

    def fly(self, pool):
        for study, spec in self.specs.items():
            data = pool.out_dir / "data" / "campaigns" / spec.name
            shutil.rmtree(data, ignore_errors=True)
            campaign.run_campaign(
                spec, data, engine=pool.engine, progress=False,
                on_row=lambda row, writer, study=study: (
                    self.rows[study].append(_statistics_row(study, row)), pool.bar.update(1),
                    pool.handle_ready()))

    def write(self, pool):
        pool.summary.update(_statistics_summary(self.rows, self.specs, pool.laws, pool.out_dir))


def _sections(names, laws: list[str]) -> dict:
    """The sections asked for, by name, in the order their jobs are submitted (the longest first)."""
    made = {"learning": lambda: _Single("learning", _learning_study),
            "calibrated": _Calibrated,
            "second-order": lambda: _Single("second_order", _second_order),
            "cases": _Cases, "airframes": lambda: _Seeds(laws, "airframe_seeds"),
            "seeds": lambda: _Seeds(laws), "statistics": lambda: _Statistics(laws)}
    return {name: make() for name, make in made.items() if name in names}


def reproduce(out_dir: Path, sections=SECTIONS, workers: int | None = None,
              progress: bool = True) -> dict:
    """Run the paper's studies on an embedded Dask cluster; write the report, summary, figures
    and data.

    Parameters
    ----------
    out_dir : pathlib.Path
        The folder (made if missing): report.md, report.html, summary.json, figures/, data/
        (the statistics campaigns' datasets under data/campaigns/, flown afresh each time).
    sections : sequence of str
        Some of :data:`SECTIONS`.
    workers : int, optional
        Worker processes; default: all cores.
    progress : bool
        Show a progress bar.

    Returns
    -------
    dict
        What summary.json holds (one object a study), plus ``elapsed_s``.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    laws = list(LAWS)
    parts = _sections(sections, laws)
    total = sum(part.jobs(laws) for part in parts.values())
    with campaign.Engine(None, workers) as engine, tqdm(
        total=total, desc="slflc reproduce", unit="job", disable=not progress, leave=True
    ) as bar:
        pool = _Pool(engine, bar, out_dir, laws)
        for part in parts.values():
            part.submit(pool)
        if "cases" in parts:
            parts["cases"].wait(pool)
        if "statistics" in parts:
            parts["statistics"].fly(pool)
        # the sections write once their results are in, while the last panels are drawn
        written = False
        for future in itertools.chain([None], pool.pending):
            if future is not None:
                pool.handle(future)
            if not written and not pool.results_due:
                _write_sections(parts, pool)
                written = True
    summary = pool.summary
    summary["elapsed_s"] = time.perf_counter() - started
    save_summary(out_dir, summary)
    learning = ({case: _learning(case, responses["sl_flc"])
                 for case, responses in parts["cases"].responses.items() if "sl_flc" in responses}
                if "cases" in parts else None)
    write_report(summary, out_dir, sections, learning)
    return summary


def _write_sections(parts: dict, pool: _Pool) -> None:
    for name in ("cases", "statistics", "airframes", "calibrated", "seeds"):
        if name in parts:
            parts[name].write(pool)


def _learning(case: str, response) -> dict:
    controller = case_studies.load_case(case).controller
    return prose.learning(response, controller.dead_zone_position, controller.dead_zone_velocity)


def _levels(spec) -> list[str]:
    return list(dict.fromkeys(spec.tags["level"]))


def _statistics_summary(statistics, specs, laws, out_dir: Path) -> dict:
    import pandas as pd  # here: `slflc --help` need not import it

    mass_jobs, wind_jobs = specs["mass_drop"], specs["wind"]
    levels = {l: i for i, l in enumerate(_levels(mass_jobs) + _levels(wind_jobs))}
    frame = pd.DataFrame(sorted(statistics["mass_drop"] + statistics["wind"],  # in run order
                                key=lambda r: (levels[r["level"]], r["run"], laws.index(r["law"]))))
    (out_dir / "data").mkdir(parents=True, exist_ok=True)
    with replacing(out_dir / "data" / "statistics.parquet") as tmp:
        frame.to_parquet(tmp, index=False)
    mass = case_studies.group_statistics(statistics["mass_drop"], _levels(mass_jobs), laws)
    mass_ss = case_studies.group_statistics(statistics["mass_drop"], _levels(mass_jobs), laws,
                                           "steady_state_mean_euclidean_error_m")
    wind = case_studies.group_statistics(statistics["wind"], _levels(wind_jobs), laws)
    figures = out_dir / "figures" / "statistics"
    plots.box_plot(mass, figures / "fig8_mass_drop.png",
                   "Fig. 8: mean Euclidean error, four abrupt weight drops x 10 runs")
    plots.box_plot(mass_ss, figures / "fig9_mass_drop_steady_state.png",
                   f"Fig. 9: steady-state (last {case_studies.STEADY_STATE_WINDOW_S:g} s) mean Euclidean error",
                   "steady-state mean Euclidean error (m)")
    plots.box_plot(wind, figures / "fig12_wind.png",
                   "Fig. 12: mean Euclidean error, three fan speeds x 10 runs")
    # each law's growth with its bootstrap interval, and the comparisons the prose words
    growth = {study: {law: growth_interval(g, law) for law in laws}
              for study, g in (("mass_drop", mass), ("wind", wind))}
    return {
        "stats_mass_drop": mass,
        "stats_mass_drop_steady_state": mass_ss,
        "stats_wind": wind,
        "stats_growth_m": {study: {law: g["growth_m"] for law, g in by_law.items()}
                           for study, by_law in growth.items()},
        "stats_growth": growth,
        "stats_growth_paired": {study: _growth_comparisons(g, laws)
                                for study, g in (("mass_drop", mass), ("wind", wind))},
        # the runs that ended early (crashed, diverged), per campaign and law
        "stats_failed": {study: {law: sum(1 for r in statistics[study] if r["law"] == law
                                          and flight_exit_code(r["exit_status"]) == FAILED)
                                 for law in laws} for study in ("mass_drop", "wind")},
    }


def _growth_comparisons(grouped: dict, laws: list[str]) -> dict:
    """SL-FLC's growth against FLC's (the paper's claim) and the least growth against the next
    least: ``{"sl_flc_vs_flc": ..., "least_vs_next": ...}`` (:func:`growth_comparison`)."""
    out = {}
    if "sl_flc" in laws and "flc" in laws:
        out["sl_flc_vs_flc"] = growth_comparison(grouped, "sl_flc", "flc")
    ranked = sorted(laws, key=lambda law: case_studies.growth(grouped, law))
    if len(ranked) > 1:
        out["least_vs_next"] = growth_comparison(grouped, ranked[0], ranked[1])
    return out


# ---- the report ------------------------------------------------------------------------------
# One function a section; every sentence that compares or quotes a number comes from
# slflc.report.prose, computed from the summary (and, for SL-FLC's learning, the flights).

# the order of the cases' table: the paper's two, then the baselines it does not fly
#: the report's order: FLC and SL-FLC first, then the registry's other laws in its order
REPORT_LAWS = ("flc", "sl_flc", *(law for law in LAWS if law not in ("flc", "sl_flc")))
#: The improvement of SL-FLC over FLC each case must show: (measure, at least %, the paper's key).
REQUIRED_IMPROVEMENT = {"case_I": ("mean_abs_z_error", 60.0, "z_improvement_pct"),
                        "case_II": ("mean_abs_z_error", 25.0, "z_improvement_pct"),
                        "case_III": ("mean_euclidean_error", 40.0, "euclidean_improvement_pct")}
CASE_FIGURES = {"case_I": 7, "case_II": 10, "case_III": 11}


def _pct(value) -> str:
    return "-" if value is None else f"{value:.2f} %"


def write_report(summary: dict, out_dir: Path, sections=SECTIONS,
                 learning: dict[str, dict] | None = None) -> None:
    """Write DIR/report.md and DIR/report.html from a reproduce summary.

    Parameters
    ----------
    summary : dict
        The objects of summary.json (plus ``elapsed_s``); a section is reported when its objects
        are present.
    out_dir : pathlib.Path
        The reproduce folder: the report goes here, its figures are read from DIR/figures/.
    sections : sequence of str
        The sections that ran (kept for the caller; what is reported follows ``summary``).
    learning : dict, optional
        case -> :func:`slflc.report.prose.learning` of SL-FLC's flight; without it the
        report says nothing of SL-FLC's gains.
    """
    out_dir = Path(out_dir)
    rep = Report("slflc reproduce: SL-FLC (Mehndiratta et al., IEEE Access 2020) in simulation")
    _report_intro(rep, summary, out_dir)
    if "second_order" in summary:
        _report_second_order(rep, summary["second_order"], out_dir)
    cases = [c for c in case_studies.CASES if c in summary]
    view = case_views(summary)
    if cases:
        _report_cases(rep, view, cases)
        _report_improvements(rep, view, cases)
        _report_differences(rep, {**summary, **view}, cases, learning)
    if "ideal" in summary.get("seeds", {}):
        _report_seeds(rep, summary["seeds"], "ideal", shown_above=bool(cases))
    if cases:
        _report_case_figures(rep, cases, out_dir)
    if "stats_mass_drop" in summary:
        _report_statistics(rep, summary, out_dir)
    if "learning" in summary:
        _report_learning(rep, summary["learning"], out_dir)
    if "airframes" in summary:
        _report_airframes(rep, view, summary["airframes"])
    if "calibrated" in summary:
        _report_calibrated(rep, summary, view, out_dir)
    if "calibrated" in summary.get("seeds", {}):
        _report_seeds(rep, summary["seeds"], "calibrated", shown_above="calibrated" in summary)
    rep.write(out_dir)


def case_views(summary: dict, model: str = "ideal") -> dict:
    """case -> what the report compares on ``model``: the seed study's flights
    (:func:`slflc.paper.seeds.case_view`: means, intervals, failures, paired comparisons) where
    it ran, else the one flight a law of the cases' section."""
    by_case = summary.get("seeds", {}).get(model, {})
    source = summary if model == "ideal" else summary.get("calibrated", {})
    return {case: seeds.case_view(by_case[case]) if case in by_case else source[case]
            for case in case_studies.CASES if case in by_case or case in source}


def _over_seeds(view: dict, cases) -> bool:
    return bool(cases) and all(prose.over_seeds(view, c) for c in cases)


def _cell(entry: dict, key: str):
    """A table's entry for one law and measure: over seeds, the mean with its interval (and the
    failures, never averaged in); for one flight, its value."""
    if "stats" not in entry:
        return entry[key]
    st = entry["stats"]
    if st["completed"] == 0:
        return f"failed {st['failed']} of {st['seeds']}"
    return prose._interval(st[key]) + (f", failed {st['failed']} of {st['seeds']}" if st["failed"] else "")


def _report_seeds(rep: Report, s: dict, model: str, shown_above: bool = False) -> None:
    """Cases I-III over the seeds on one vehicle model: each law's mean with its 95 % interval
    and its failures (unless ``shown_above``: the section before already tabled them), SL-FLC
    against each law by their paired difference, the paper beside; with the default gains, then
    with every law's tuned ones where they were flown."""
    by_case = s[model]
    n = len(s["seeds"])
    vehicle = "idealised" if model == "ideal" else "calibrated"
    rep.heading(f"Cases I-III over {n} seeds, {vehicle} vehicle", 2 if model == "ideal" else 3)
    rep.paragraph(
        f"Every law flies each case on seeds {s['seeds'][0]}-{s['seeds'][-1]} (sensor noise and "
        "turbulence; the panels show seed 1). "
        + ("The table above gives each law's mean over them. " if shown_above else
           "Each entry is the mean error over the flights "
           f"that completed, with its {s['level']:.0%} Student-t interval in brackets; flights that "
           "crashed or diverged are counted apart, never averaged in. ")
        + "SL-FLC is compared with each law on the same seeds by the interval of their paired "
        "difference: it is called lower or higher only where that interval excludes zero.")
    _seed_table(rep, by_case, n, model, "", table=not shown_above)
    if any("tuned_laws" in by_case[c] for c in by_case):
        rep.paragraph(
            f"The same, with every law tuned on this vehicle with the same budget "
            f"(`slflc baselines`: {baselines.TRIALS} Optuna trials per law and case, on seeds "
            f"{', '.join(map(str, baselines.TUNING_SEEDS))}, none of those above; its gains and "
            "its own keys, e.g. DOB-FLC's observer bandwidth and SL-FLC's learning rates). "
            "SL-FLC is compared with each law, both tuned." + _untuned_sentence(by_case, model))
        _seed_table(rep, by_case, n, model, "tuned_")


def _untuned_sentence(by_case: dict, model: str) -> str:
    failing = []
    for case in by_case:
        for law, entry in baselines.shipped().get(model, {}).get(case, {}).items():
            if "failing" in entry:
                failing.append(f"{LAW_LABELS.get(law, law)} on {case} ({entry['failing']})")
    return (" No trial of the tuning completed for " + "; ".join(failing) + ".") if failing else ""


def _seed_table(rep: Report, by_case: dict, n: int, model: str, prefix: str, table: bool = True) -> None:
    cases = [c for c in by_case if f"{prefix}laws" in by_case[c]]
    rows = []
    for law in REPORT_LAWS:
        if not all(law in by_case[c][f"{prefix}laws"] for c in cases):
            continue
        row = [LAW_LABELS[law] + (" (tuned)" if prefix else "")]
        for case in cases:
            st = by_case[case][f"{prefix}laws"][law]
            kept = " (its defaults: no trial beat them)" if prefix and baselines.keeps_defaults(case, model, law) else ""
            row += [prose._interval(st["mean_euclidean_error_m"]) + kept, prose._interval(st["mean_abs_z_error_m"]),
                    f"{st['failed']} of {st['seeds']}"]
        rows.append(row)
    if model == "calibrated":
        paper = ["paper (one flight)"]
        for case in cases:
            p = case_studies.PAPER[case].get("sl_flc", (None, None))
            paper += [f"SL-FLC {p[0]:.4f} m" if p[0] is not None else "-",
                      f"SL-FLC {p[1]:.4f} m" if p[1] is not None else "-", ""]
        rows.append(paper)
    header = ["controller"]
    for case in cases:
        header += [f"{case} Euclidean", f"{case} abs z", f"{case} failed"]
    if table:
        rep.table(header, rows)
    stats_by_case = {c: {"laws": by_case[c][f"{prefix}laws"]} for c in cases}
    bullets = [prose.failures_sentence(stats_by_case, list(REPORT_LAWS), n)]
    reference = seeds.REFERENCE
    for case in cases:
        against = by_case[case].get(f"{prefix}paired", {}).get(reference, {})
        stats = by_case[case][f"{prefix}laws"]
        for law in REPORT_LAWS:
            if law in against:
                bullets.append(prose.seed_comparison_sentence(case, reference, law, against[law], stats))
        if "flc" in against:
            bullets.append(prose.seed_comparison_sentence(case, reference, "flc", against["flc"], stats,
                                                          "mean_abs_z_error_m"))
    rep.bullets(bullets)


def _report_intro(rep: Report, summary: dict, out_dir: Path) -> None:
    rep.paragraph(
        f"Generated by `slflc reproduce --out {out_dir}` in {summary.get('elapsed_s', 0):.1f} s on "
        f"{machine()}. All numbers are "
        "simulated; the paper's are from flights of the real tricopter. Gains and learning rates "
        "are the paper's (eqs. 45-56), not retuned per case, except in the seed study's tables "
        "of tuned laws, where every law is tuned with the same budget on each case and vehicle."
    )


def _report_second_order(rep: Report, s: dict, out_dir: Path) -> None:
    rep.heading("Section IV: the second-order example (Fig. 2)")
    rep.table(
        ["controller", "final x1", "final x2", "RMS of x1 - NCP's x1"],
        [[second_order.LABELS[k], v["final_x1"], v["final_x2"], v["rms_deviation_from_ncp"]]
         for k, v in s.items()],
    )
    study, sl = second_order.SecondOrderStudy(), s["sl_flc"]
    rep.paragraph(
        f"The paper predicts FLC settling at x1 = d/k1 = {study.w / study.k1_des:g}, FLC-I reaching "
        f"0 after an overshoot, and SL-FLC following the nominal response with d_hat -> {study.w:g}. "
        f"We get SL-FLC d_hat = {sl['final_d_hat']:.4f}, gains k = [{sl['final_k1']:.2f}, "
        f"{sl['final_k2']:.2f}]. " + prose.second_order_sentence(s, second_order.LABELS)
        + " " + prose.second_order_pid_sentence(s, second_order.LABELS)
    )
    rep.figures(sorted((out_dir / "figures" / "second_order").glob("*.png")), "Fig. 2 panels a-f")


def _report_cases(rep: Report, view: dict, cases: list[str]) -> None:
    rep.heading("Section V-B: the three experiments, ours beside the paper's")
    seeded = _over_seeds(view, cases)
    if seeded:
        n = next(iter(view[cases[0]].values()))["seeds"]
        rep.paragraph(f"Ours: the mean over {n} seeds (sensor noise and turbulence) with its 95 % "
                      "interval, over the flights that completed (failures counted apart); the "
                      "laws are compared by the paired difference on the same seeds. The paper's "
                      "are one flight each. The panels below are seed 1's flights.")
    rows = []
    for case in cases:
        ours, paper = view[case], case_studies.PAPER[case]
        for law in (law for law in REPORT_LAWS if law in ours):
            p = paper.get(law, (None, None))
            rows.append([case, LAW_LABELS[law], p[0], _cell(ours[law], prose.EUCLIDEAN),
                         p[1], _cell(ours[law], prose.ABS_Z)])
    rep.table(["case", "controller", "paper Euclidean (m)", "ours Euclidean (m)",
               "paper mean abs z (m)", "ours mean abs z (m)"], rows)
    laws = [law for law in REPORT_LAWS if all(law in view[c] for c in cases)]
    rep.paragraph("PID-equivalent is SL-FLC's PID of eq. 29 at its initial gains (its learning "
                  "of gains switched off); L1 is FLC with L1 adaptive augmentation (Hovakimyan "
                  "and Cao 2010; Wu et al. 2023); INDI increments the command from the measured "
                  "acceleration (Smeur et al. 2016; Tal and Karaman 2021) and alone reads the "
                  "simulated accelerometer.")
    rep.paragraph(prose.lowest_sentence(view, cases, laws) + " "
                  + prose.dominance_sentence(view, cases, laws))


def _report_improvements(rep: Report, view: dict, cases: list[str]) -> None:
    rows = []
    for case in cases:
        measure, need, paper_key = REQUIRED_IMPROVEMENT[case]
        got, ci, verdict = prose.improvement(view[case], measure, need)
        rows.append([case, measure.replace("_", " "), _pct(case_studies.PAPER[case][paper_key]),
                     _pct(got) + ci, f">= {need:.0f} %", verdict if ci else verdict.replace("not", "NOT")])
    seeded = _over_seeds(view, cases)
    rep.paragraph("Improvement of SL-FLC over FLC in the paper's measure of each case"
                  + (" (over the seeds: the mean of each seed's improvement, its 95 % interval in "
                     "brackets; met where the whole interval clears the requirement, undecided "
                     "where it straddles it):" if seeded else ":"))
    rep.table(["case", "measure", "paper", "ours", "required", "verdict"], rows)


def _report_differences(rep: Report, summary: dict, cases: list[str],
                        learning: dict[str, dict] | None) -> None:
    scenarios = {case: case_studies.load_case(case) for case in cases}
    controllers = [s.controller for s in scenarios.values()]
    bullets = [prose.horizontal_against_paper(summary, case_studies.PAPER, cases)]
    if "case_II" in cases and case_studies.PAPER["case_II"]["flc"][1] is not None:
        height, factor = _lowest_ground_effect(scenarios["case_II"])
        bullets.append(prose.ground_effect_sentence(
            summary["case_II"]["flc"]["mean_abs_z_error_m"], case_studies.PAPER["case_II"]["flc"][1],
            100.0 * (factor - 1.0), height))
    if learning:
        bullets.append(prose.learning_sentence(
            learning, prose.span([v for c in controllers for v in c.dead_zone_position], "m"),
            prose.span([v for c in controllers for v in c.dead_zone_velocity], "m/s")))
    laws = [law for law in REPORT_LAWS if law not in ("flc", "sl_flc")  # the baselines
            and all(law in summary[c] for c in cases)]
    if "dob_flc" in laws and all("sl_flc" in summary[c] for c in cases):
        bandwidth = prose.span([v for c in controllers for v in c.observer_gains], "/s")
        bullets.append(prose.baselines_sentence(summary, case_studies.PAPER, cases, laws, bandwidth))
    if all("sl_flc" in summary[c] and "pid_equivalent" in summary[c] for c in cases):
        bullets.append(prose.learning_against_pid(summary, cases,
                                                     growth=summary.get("stats_growth_m")))
    bullets.append(
        "We did not tune the plant to hit the paper's figures; the trim errors of the vehicle "
        "are set only so that FLC hovers offset-free with the paper's d_hat(0), as it did on "
        "the real vehicle (see the scenario files).")
    rep.heading("Where our numbers differ from the paper's, and why", 3)
    rep.bullets(bullets)


def _lowest_ground_effect(scenario) -> tuple[float, float]:
    """The rotors' height above the ground at the lowest reference point of a ground-effect
    scenario, and the thrust factor the simulator's model gives there."""
    ge, z_low = scenario.disturbances.ground_effect, scenario.trajectory.z_low
    height = z_low + ge.rotor_plane_offset - ge.ground_height
    return height, _core.ground_effect_factor(height, scenario.vehicle.rotor_radius,
                                              ge.min_height_ratio)


def _report_case_figures(rep: Report, cases: list[str], out_dir: Path) -> None:
    for case in cases:
        rep.heading(f"{case}: panel set (Fig. {CASE_FIGURES[case]})", 3)
        rep.figures(sorted((out_dir / "figures" / case).glob("*.png")))


def _report_statistics(rep: Report, summary: dict, out_dir: Path) -> None:
    rep.heading("Statistics (Figs. 8, 9 and 12)")
    growth, intervals = summary["stats_growth_m"], summary.get("stats_growth")
    rows = [[study, LAW_LABELS[law], value] + (["[{:.4f}, {:.4f}]".format(*intervals[study][law]["ci95"])]
                                               if intervals else [])
            for study in ("mass_drop", "wind") for law, value in growth[study].items()]
    runs = {len(values) for study in ("stats_mass_drop", "stats_wind")
            for level in summary.get(study, {}).values() for values in level.values()}
    failed = {(study, law): n for study, by_law in summary.get("stats_failed", {}).items()
              for law, n in by_law.items() if n}
    per_level = (f" ({'/'.join(str(n) for n in sorted(runs))} runs a level; "
                 + ("ended early: " + ", ".join(f"{LAW_LABELS[law]} {n} in {study}"
                                                for (study, law), n in failed.items())
                    if failed else "none ended early") + ")") if runs else ""
    rep.paragraph(
        "Rise of the median per-run mean Euclidean error from the lowest to the highest level "
        f"(m), with its 95 % bootstrap interval over the runs{per_level}; the paper reports that "
        "SL-FLC's error grows much less than FLC's. "
        + prose.growth_sentence(growth, summary.get("stats_growth_paired"))
    )
    rep.table(["campaign", "controller", "growth (m)"] + (["95 % interval (m)"] if intervals else []),
              rows)
    rep.figures(sorted((out_dir / "figures" / "statistics").glob("*.png")))


def _report_learning(rep: Report, s: dict, out_dir: Path) -> None:
    rep.heading("What the learning does (Remark 12, noise, an hour of flight)")
    rep.paragraph(prose.pid_equivalence_sentence())
    b = s["alpha_d_boundaries"]
    rep.paragraph(prose.alpha_d_sentence(s["alpha_d_sweep"], {**b, "paper_alpha_d": s.get("paper_alpha_d", 0.4)}))
    rep.paragraph("Each row: the flights that completed (a diverged or crashed flight has no error "
                  "figure; where none completed, every flight), their mean Euclidean error with its "
                  "95 % interval and their largest; how many flights ended early, and on how many "
                  "seeds the trajectory was lost (more than 1 m off, or ended early).")
    rep.table(["alpha_d (all axes)", "mean Euclid (m), completed", "max Euclid (m), completed", "status",
               "trajectory lost"],
              [[row["alpha_d"], prose.row_interval(row),
                row["max_euclidean_error_m"], row["status"],
                f"{row.get('lost_seeds', int(row['lost']))} of {row.get('seeds', 1)}"]
               for row in s["alpha_d_sweep"]])
    rep.paragraph(prose.noise_sentence(s["noise_sweep"]))
    rep.paragraph(prose.long_flight_sentence(s["long_flight"]))
    rep.figures(sorted((out_dir / "figures" / "learning").glob("*.png")))


def _report_airframes(rep: Report, view: dict, airframes: dict) -> None:
    """The cases on the other airframes over the seeds, beside the tricopter's."""
    rep.heading("The three cases on other multirotors")
    others = {a: {case: seeds.case_view(e) for case, e in by_case.items()} for a, by_case in airframes.items()}
    cases = [c for c in case_studies.CASES if all(c in others[a] for a in others)]
    rep.paragraph(
        "The same scenarios (trajectories, payloads, fans, gains, learning rates, trim errors) "
        "flown with another airframe's preset in place of the tricopter's (PX4's X500 quadrotor "
        "and Typhoon H480 hexarotor: mass, inertia, rotor constants and geometry; the scenario's "
        "own take-off mass is kept), on the same seeds as the tricopter's: each entry is the mean "
        "with its 95 % interval. They have no tilting rear rotor, so neither its side force "
        "nor its drag-torque trim, and faster rotors (12.5 ms against 30 ms).")
    every_one = {"tricopter": view, **others}
    if all(c in view for c in cases):
        header = ["case", "controller"]
        for a in every_one:
            header += [f"{a} Euclidean (m)", f"{a} abs z (m)"]
        rep.table(header, [[case, LAW_LABELS[law], *(_cell(every_one[a][case][law], k)
                                                       for a in every_one for k in (prose.EUCLIDEAN, prose.ABS_Z))]
                           for case in cases for law in REPORT_LAWS if all(law in every_one[a][case] for a in every_one)])
    sentences = [prose.airframe_sentence({c: view[c] for c in cases if c in view}, others[a], cases,
                                         REQUIRED_IMPROVEMENT, _core.airframes[a]["label"])
                 for a in others]
    sentences += [f"On the {_core.airframes[a]['label']}: "
                  + prose.lowest_sentence(others[a], cases, list(REPORT_LAWS)) for a in others]
    if len(others) > 1:
        sentences.append(prose.airframes_agree_sentence(others, cases, list(REPORT_LAWS)))
    rep.bullets(sentences)


def _provenance_sentence(provenance: dict) -> str:
    bounded = provenance.get("bounded_by_real_flights", {})
    if not bounded:
        return " No key was bounded by real flights: every one was fitted to the paper's numbers."
    return (" From real flights: " + ", ".join(
        f"{k} was searched only up to {v[0]:.3g}, the largest level of the real flights it was "
        f"measured on ({v[1]})" for k, v in bounded.items())
        + "; every key was then fitted to the paper's FLC numbers within those bounds.")


def _report_calibrated(rep: Report, summary: dict, ideal: dict, out_dir: Path) -> None:
    cal = summary["calibrated"]
    view = case_views(summary, "calibrated")
    cases = [c for c in case_studies.CASES if c in view]
    seeded = _over_seeds(view, cases)
    rep.heading("The calibrated vehicle: FLC fitted to the paper, the other laws predicted")
    rep.paragraph(
        "`slflc calibrate` fitted the [unmodelled] dynamics (set-point delay, attitude-loop lag, "
        "level wander, vibration, battery thrust loss) so that FLC's errors in the three cases "
        "match the paper's FLC errors; it never flew another law. Every row below but FLC's is "
        "therefore an out-of-sample prediction"
        + (", each the mean over the seeds with its 95 % interval (a law that crashed or "
           "diverged is counted as failing, never given an error)" if seeded else "")
        + ". Fitted keys: "
        + ", ".join(f"{k} = {v:.4g}" for k, v in cal["unmodelled"].items()) + "."
        + _provenance_sentence(calibration.shipped_provenance()))
    rows = []
    for case in cases:
        paper = case_studies.PAPER[case]
        for law in (law for law in REPORT_LAWS if law in view[case]):
            p = paper.get(law, (None, None))
            i, c = ideal.get(case, {}).get(law), view[case][law]
            rows.append([case, LAW_LABELS[law], "fitted" if law == "flc" else "predicted",
                         p[0], None if i is None else _cell(i, prose.EUCLIDEAN), _cell(c, prose.EUCLIDEAN),
                         p[1], None if i is None else _cell(i, prose.ABS_Z), _cell(c, prose.ABS_Z)])
    rep.table(["case", "controller", "role", "paper Euclid (m)", "idealised", "calibrated",
               "paper abs z (m)", "idealised", "calibrated"], rows)
    rep.bullets(prose.calibration_sentences(view, case_studies.PAPER, cases, REQUIRED_IMPROVEMENT))
    if cal.get("remark12"):
        rep.paragraph(prose.remark12_sentence(cal["remark12"]))
        rep.table(["alpha_d", "idealised: mean Euclid, completed", "d_hat oscillation (RMS)",
                   "calibrated: mean Euclid, completed", "d_hat oscillation (RMS)"],
                  [[a["alpha_d"], *prose.remark12_cells(a), *prose.remark12_cells(b)]
                   for a, b in zip(cal["remark12"]["ideal"], cal["remark12"]["calibrated"])])
    for case in cases:
        rep.heading(f"{case} on the calibrated vehicle: panels, gains and d_hat "
                    f"(Fig. {CASE_FIGURES[case]})", 3)
        rep.figures(sorted((out_dir / "figures" / "calibrated" / case).glob("*.png")))
