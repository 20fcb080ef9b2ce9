"""``slflc reproduce``: Section IV, the three cases and their statistics, with a report.

Simulations and figures run in a process pool over all cores; a progress bar counts the jobs.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from slflc import bench, flight, plots, runs
from slflc.report import Report
from slflc.scenario import LAW_LABELS
from slflc.studies import experiments, second_order
from slflc.summary import save_summary

SECTIONS = ("second-order", "cases", "statistics")


# ---- work done in the pool (top-level so that it pickles) ------------------------------------

def _fly_case(case: str, law: str):
    scenario = experiments.load_case(case)
    return ("case", case, law, flight.simulate(scenario, law))


def _fly_statistics(job: experiments.StatisticsRun, law: str):
    return ("statistics", job.study, law, experiments.fly_statistics_run(job, law))


def _plot_case(case: str, responses: dict, out_dir: Path, events: list[float]):
    plots.flight_panels(responses, out_dir, title=f"{case}: {experiments.load_case(case).description}",
                        events=events)
    return ("figures", case, None, None)


def _second_order(out_dir: Path):
    return ("second_order", None, None, second_order.reproduce(out_dir))


# ---- orchestration ---------------------------------------------------------------------------

def reproduce(out_dir: Path, sections=SECTIONS, workers: int | None = None,
              progress: bool = True) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    workers = workers or os.cpu_count() or 1
    laws = ["flc", "flc_i", "sl_flc", "dob_flc"]
    case_responses: dict[str, dict] = {case: {} for case in experiments.CASES}
    statistics: dict[str, list[dict]] = {"mass_drop": [], "wind": []}
    mass_jobs = experiments.mass_drop_runs() if "statistics" in sections else []
    wind_jobs = experiments.wind_runs() if "statistics" in sections else []
    summary: dict = {}

    total = (("second-order" in sections) + ("cases" in sections) * len(experiments.CASES) * (len(laws) + 1)
             + len(mass_jobs + wind_jobs) * len(laws))
    with ProcessPoolExecutor(max_workers=workers) as pool, tqdm(
        total=total, desc="slflc reproduce", unit="job", disable=not progress, leave=True
    ) as bar:
        futures = []

        def submit(fn, *args):
            futures.append(pool.submit(fn, *args))

        if "second-order" in sections:
            submit(_second_order, out_dir)
        if "cases" in sections:
            for case in experiments.CASES:
                for law in laws:
                    submit(_fly_case, case, law)
        for job in mass_jobs + wind_jobs:
            for law in laws:
                submit(_fly_statistics, job, law)

        pending = list(futures)
        while pending:
            done_now = []
            for future in as_completed(pending):
                kind, key, law, value = future.result()
                done_now.append(future)
                bar.update(1)
                if kind == "second_order":
                    summary["second_order"] = value
                elif kind == "case":
                    case_responses[key][law] = value
                    if len(case_responses[key]) == len(laws):
                        ordered = {l: case_responses[key][l] for l in laws}
                        case_responses[key] = ordered
                        events = experiments.load_case(key).disturbances.payload_drops.times
                        new = pool.submit(_plot_case, key, ordered, out_dir / "figures" / key, events)
                        futures.append(new)
                        pending.append(new)
                elif kind == "statistics":
                    statistics[key].append(value)
                break  # re-enter as_completed with any newly submitted futures
            pending = [f for f in pending if f not in done_now]

    if "cases" in sections:
        data = out_dir / "data"
        for case, responses in case_responses.items():
            runs.write_responses(responses, data / f"{case}.parquet")
            summary[case] = runs.summarize(responses)
    if "statistics" in sections:
        summary.update(_statistics_summary(statistics, mass_jobs, wind_jobs, laws, out_dir))
    for key, value in summary.items():
        save_summary(out_dir, key, value)
    elapsed = time.perf_counter() - started
    summary["elapsed_s"] = elapsed
    save_summary(out_dir, "elapsed_s", elapsed)
    write_report(summary, out_dir, sections)
    return summary


def _levels(jobs) -> list[str]:
    return list(dict.fromkeys(j.level for j in jobs))


def _statistics_summary(statistics, mass_jobs, wind_jobs, laws, out_dir: Path) -> dict:
    frame = pd.DataFrame(statistics["mass_drop"] + statistics["wind"])
    (out_dir / "data").mkdir(parents=True, exist_ok=True)
    frame.to_parquet(out_dir / "data" / "statistics.parquet", index=False)
    mass = experiments.group_statistics(statistics["mass_drop"], _levels(mass_jobs), laws)
    mass_ss = experiments.group_statistics(statistics["mass_drop"], _levels(mass_jobs), laws,
                                           "steady_state_mean_euclidean_error_m")
    wind = experiments.group_statistics(statistics["wind"], _levels(wind_jobs), laws)
    figures = out_dir / "figures" / "statistics"
    plots.box_plot(mass, figures / "fig8_mass_drop.png",
                   "Fig. 8: mean Euclidean error, four abrupt weight drops x 10 runs")
    plots.box_plot(mass_ss, figures / "fig9_mass_drop_steady_state.png",
                   f"Fig. 9: steady-state (last {experiments.STEADY_STATE_WINDOW_S:g} s) mean Euclidean error",
                   "steady-state mean Euclidean error (m)")
    plots.box_plot(wind, figures / "fig12_wind.png",
                   "Fig. 12: mean Euclidean error, three fan speeds x 10 runs")
    return {
        "stats_mass_drop": mass,
        "stats_mass_drop_steady_state": mass_ss,
        "stats_wind": wind,
        "stats_growth_m": {
            "mass_drop": {law: experiments.growth(mass, law) for law in laws},
            "wind": {law: experiments.growth(wind, law) for law in laws},
        },
    }


# ---- the report ------------------------------------------------------------------------------

def _pct(value) -> str:
    return "-" if value is None else f"{value:.2f} %"


def write_report(summary: dict, out_dir: Path, sections) -> None:
    rep = Report("slflc reproduce: SL-FLC (Mehndiratta et al., IEEE Access 2020) in simulation")
    rep.paragraph(
        f"Generated by `slflc reproduce --out {out_dir}` in {summary.get('elapsed_s', 0):.1f} s on "
        f"{bench.machine()}. All numbers are "
        "simulated; the paper's are from flights of the real tricopter. Gains and learning rates "
        "are the paper's (eqs. 45-56), not retuned per case."
    )
    if "second_order" in summary:
        s = summary["second_order"]
        rep.heading("Section IV: the second-order example (Fig. 2)")
        rep.table(
            ["controller", "final x1", "final x2", "RMS of x1 - NCP's x1"],
            [[second_order.LABELS[k], v["final_x1"], v["final_x2"], v["rms_deviation_from_ncp"]]
             for k, v in s.items()],
        )
        sl = s["sl_flc"]
        rep.paragraph(
            f"The paper predicts FLC settling at x1 = d/k1 = 0.2, FLC-I reaching 0 after an "
            f"overshoot, and SL-FLC following the nominal response with d_hat -> 5. We get SL-FLC "
            f"d_hat = {sl['final_d_hat']:.4f}, gains k = [{sl['final_k1']:.2f}, {sl['final_k2']:.2f}]."
        )
        rep.figures(sorted((out_dir / "figures" / "second_order").glob("*.png")), "Fig. 2 panels a-f")

    cases = [c for c in experiments.CASES if c in summary]
    if cases:
        rep.heading("Section V-B: the three experiments, ours beside the paper's")
        rows = []
        for case in cases:
            ours, paper = summary[case], experiments.PAPER[case]
            for law in ("flc", "sl_flc", "flc_i", "dob_flc"):
                p = paper.get(law, (None, None))
                rows.append([case, LAW_LABELS[law], p[0], ours[law]["mean_euclidean_error_m"],
                             p[1], ours[law]["mean_abs_z_error_m"]])
        rep.table(["case", "controller", "paper Euclidean (m)", "ours Euclidean (m)",
                   "paper mean abs z (m)", "ours mean abs z (m)"], rows)
        checks = []
        required = {"case_I": ("mean_abs_z_error", 60.0, "z_improvement_pct"),
                    "case_II": ("mean_abs_z_error", 25.0, "z_improvement_pct"),
                    "case_III": ("mean_euclidean_error", 40.0, "euclidean_improvement_pct")}
        imp_rows = []
        for case in cases:
            measure, need, paper_key = required[case]
            got = summary[case]["improvement_pct"][measure]
            imp_rows.append([case, measure.replace("_", " ").replace("abs z", "abs z"), _pct(experiments.PAPER[case][paper_key]),
                             _pct(got), f">= {need:.0f} %", "met" if got >= need else "NOT met"])
            checks.append(got >= need)
        rep.paragraph("Improvement of SL-FLC over FLC in the paper's measure of each case:")
        rep.table(["case", "measure", "paper", "ours", "required", "verdict"], imp_rows)
        rep.heading("Where our numbers differ from the paper's, and why", 3)
        rep.bullets([
            "Euclidean errors of Cases I and II are lower than the paper's for every law: the "
            "simulated vehicle has a perfect attitude loop model, no frame vibration and no "
            "unmodelled aerodynamics, so its horizontal tracking is better than the real one's. "
            "The z errors, driven by the modelled disturbances, are close to the paper's.",
            "Case II: our FLC's |z| error is lower than the paper's because the only vertical "
            "disturbance modelled is the Cheeseman-Bennett ground effect (+6.9 % thrust at 0.125 m); "
            "the real vehicle also meets ground-induced turbulence and recirculation.",
            "SL-FLC's gains hardly change here (the paper's grow, k_w with each drop): with the "
            "authors' dead zone (0.15-0.2 m, 0.07 m/s, Remark 6) the simulated errors seldom leave "
            "it, so the learning is carried by d_hat.",
            "FLC-I and the disturbance-observer baseline (DOB-FLC) are not in the paper. With the "
            "paper's gains, DOB-FLC (observer bandwidth 2 /s) beats SL-FLC in every case here: an "
            "observer that needs no learning of gains is a strong baseline for slowly varying "
            "disturbances.",
            "We did not tune the plant to hit the paper's figures; the trim errors of the vehicle "
            "are set only so that FLC hovers offset-free with the paper's d_hat(0), as it did on "
            "the real vehicle (see the scenario files).",
        ])
        for case in cases:
            rep.heading(f"{case}: panel set (Fig. {dict(case_I=7, case_II=10, case_III=11)[case]})", 3)
            rep.figures(sorted((out_dir / "figures" / case).glob("*.png")))

    if "stats_mass_drop" in summary:
        rep.heading("Statistics (Figs. 8, 9 and 12)")
        g = summary["stats_growth_m"]
        rows = [[study, LAW_LABELS[law], value] for study in ("mass_drop", "wind")
                for law, value in g[study].items()]
        rep.paragraph(
            "Rise of the median per-run mean Euclidean error from the lowest to the highest level "
            "(m); the paper reports that SL-FLC's error grows much less than FLC's."
        )
        rep.table(["campaign", "controller", "growth (m)"], rows)
        rep.figures(sorted((out_dir / "figures" / "statistics").glob("*.png")))
    rep.write(out_dir)
