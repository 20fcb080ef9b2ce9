"""Speed figures of the toolkit (``slflc bench``). Each figure is measured, never assumed."""

from __future__ import annotations

import json
import time

import click

from slflc import _core
from slflc.cli.errors import fail_on_value_error
from slflc.report.summary import machine
from slflc.paper import reproduce, second_order
from slflc.scenario.configuration import flight_config
from slflc.scenario.files import parse_scenario
from slflc.experiments import campaign as campaigns


def best_of(repeats: int, fn) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def python_step_us(steps: int = 100_000) -> float:
    """Mean time of one SL-FLC axis step called from Python (binding overhead included)."""
    study = second_order.SecondOrderStudy()
    axis = _core.SlflcAxis(study.controller_params("sl_flc"))
    step = axis.step

    def loop():
        for i in range(steps):
            step(1e-3 * i, 0.5, 0.0, 0.0, 0.0, 0.01)

    return best_of(3, loop) / steps * 1e6


def second_order_study_s() -> float:
    """Wall time of the whole Section IV simulation (every controller of the study), without figures."""
    return best_of(5, second_order.run_study)


def flight_realtime_factor(repeats: int = 5, airframe: str = "tricopter") -> float:
    """Simulated seconds per wall second: a 60 s 8-shape flight with SL-FLC on one core."""
    scenario = parse_scenario({"duration": 60.0, "vehicle": {"airframe": airframe}})
    config = flight_config(scenario, "sl_flc")
    return 60.0 / best_of(repeats, lambda: _core.simulate_flight(config))


def reproduce_s() -> float:
    """Wall time of the whole `slflc reproduce` (all studies, figures and report), all cores."""
    import tempfile
    from pathlib import Path


    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        reproduce.reproduce(Path(out), progress=False)
        return time.perf_counter() - start


def campaign_throughput(flights: int = 256, duration: float = 60.0, workers: int | None = None) -> dict:
    """`slflc campaign` on Case III with SL-FLC at ``flights`` seeds, ``duration`` s each: flights
    per second serially and on an embedded LocalCluster (all cores), the cluster's start-up, and
    the scheduling overhead per flight as a fraction of a flight's own time (the workers' busy
    time against the flights' own times, and the cluster's against the serial run)."""
    import tempfile


    spec = campaigns.parse_campaign({
        "name": "bench", "scenario": "case_III_wind.toml", "controllers": ["sl_flc"],
        "set": {"duration": duration},
        "factors": {"seed": {"values": list(range(1, flights + 1))}}}, "bench")
    with tempfile.TemporaryDirectory() as out:
        serial = campaigns.run_campaign(spec, f"{out}/serial", "serial", progress=False)
        start = time.perf_counter()
        with campaigns.Engine(None, workers) as engine:
            startup = time.perf_counter() - start
            cluster = campaigns.run_campaign(spec, f"{out}/cluster", progress=False, engine=engine)
            n = engine.n_workers
    own = float(cluster.rows["flight_s"].sum())
    return {
        "campaign_flight_s": duration,
        "campaign_flights": flights,
        "campaign_serial_flights_per_s": flights / serial.elapsed_s,
        "campaign_cluster_workers": n,
        "campaign_cluster_flights_per_s": flights / cluster.elapsed_s,
        "campaign_cluster_startup_s": startup,
        "campaign_overhead_per_flight_pct": 100.0 * (n * cluster.elapsed_s - own) / own,
        "campaign_cluster_vs_serial_overhead_pct": 100.0 * (n * cluster.elapsed_s - serial.elapsed_s) / serial.elapsed_s,
    }


def run(quick: bool = False) -> dict:
    figures = {
        "axis_step_ns": min(_core.time_slflc_axis_step(200_000 if quick else 2_000_000) for _ in range(3)),
        "python_step_us": python_step_us(20_000 if quick else 100_000),
        "second_order_study_s": second_order_study_s(),
        "flight_realtime_factor": flight_realtime_factor(2 if quick else 7),
        **{f"flight_realtime_factor_{a}": flight_realtime_factor(2 if quick else 7, a)
           for a in _core.airframes if a != "tricopter"},
        **campaign_throughput(8 if quick else 256, 10.0 if quick else 60.0),
        "machine": machine(),
    }
    if not quick:
        figures["reproduce_s"] = reproduce_s()
    return figures


@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Fewer repetitions (for smoke tests).")
@fail_on_value_error
def bench(as_json: bool, quick: bool) -> None:
    """Measure the speed of the core, the binding and the studies."""
    figures = run(quick=quick)
    if as_json:
        click.echo(json.dumps(figures))
    else:
        for key, value in figures.items():
            click.echo(f"{key:>24}: {value:.4g}" if isinstance(value, float) else f"{key:>24}: {value}")
