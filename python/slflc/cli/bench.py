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
from slflc.experiments import campaign as campaigns, campaign_spec
from slflc.experiments.campaign_flight import METRIC_COLUMNS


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
    # flights for half a second first: on a virtual machine a fresh process's first few run at
    # half speed, and the quick bench times only two
    warm_until = time.perf_counter() + 0.5
    while time.perf_counter() < warm_until:
        _core.simulate_flight(config)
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


    spec = campaign_spec.parse_campaign({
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
    import os

    figures = {
        "load_average_before": os.getloadavg()[0],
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
    figures["load_average_after"] = os.getloadavg()[0]
    return figures


# ---- beside the peers (`slflc bench --peers`) ---------------------------------------------------
# What a user would otherwise pick, measured in the same run on the same machine: slflc's one
# flight and its batch on all cores, RotorPy's Multirotor with SE3Control at 100 Hz, and
# crazyflow at 1, 64 and 1,024 worlds with its state controller at slflc's physics rate. A peer
# that is not installed (or fails) is one line saying so, not a traceback.

def slflc_batch(flights: int | None = None, repeats: int = 2) -> dict:
    """Drone-seconds per wall second of 60 s 8-shape SL-FLC flights (distinct seeds) flown by
    one ``simulate_many`` call on every core, with their records and summary-only, and the
    threads it used."""
    import os

    threads = os.cpu_count() or 1
    flights = flights or 16 * threads  # many per thread: the batch's last flight ends a short tail
    scenario = parse_scenario({"duration": 60.0})
    configs = [flight_config(scenario, "sl_flc", seed) for seed in range(1, flights + 1)]
    wall = best_of(repeats, lambda: _core.simulate_many(configs, threads=0))
    metrics = best_of(repeats, lambda: _core.simulate_many(configs, threads=0, columns=METRIC_COLUMNS))
    summary = best_of(repeats, lambda: _core.simulate_many(configs, threads=0, columns=False))
    return {"slflc_batch_drone_s_per_s": flights * 60.0 / wall,
            "slflc_batch_metric_columns_drone_s_per_s": flights * 60.0 / metrics,
            "slflc_batch_summary_drone_s_per_s": flights * 60.0 / summary,
            "slflc_batch_threads": threads, "slflc_batch_flights": flights}


def rotorpy_realtime_factor(seconds: float = 10.0) -> float:
    """RotorPy's Crazyflie Multirotor under its SE3Control at 100 Hz on a figure-eight."""
    import numpy as np
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.lissajous_traj import TwoDLissajous
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=TwoDLissajous(A=1.3, B=0.65, a=1, b=2, height=1.5), sim_rate=100)
    env.vehicle.initial_state = {"x": np.array([0.0, 0.0, 1.5]), "v": np.zeros(3),
                                 "q": np.array([0.0, 0.0, 0.0, 1.0]), "w": np.zeros(3),
                                 "wind": np.zeros(3), "rotor_speeds": np.ones(4) * 1788.53}
    start = time.perf_counter()
    env.run(t_final=seconds, use_mocap=False, terminate=False, plot=False, animate_bool=False,
            verbose=False)
    return seconds / (time.perf_counter() - start)


def crazyflow_drone_s_per_s(worlds: int, seconds: float = 10.0, physics_hz: int = 600) -> float:
    """:func:`crazyflow_in_process` in a fresh interpreter (crazyflow needs SCIPY_ARRAY_API=1
    before scipy is first imported, and JAX its own threads)."""
    import json
    import os
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "slflc.cli.bench", "--crazyflow", str(worlds),
                          str(seconds), str(physics_hz)], capture_output=True, text=True,
                         env={**os.environ, "SCIPY_ARRAY_API": "1"}, timeout=900)
    lines = [l for l in out.stdout.splitlines() if l.startswith("{")]
    if out.returncode != 0 or not lines:
        raise RuntimeError((out.stderr.strip().splitlines() or ["no output"])[-1])
    return json.loads(lines[-1])["drone_s_per_s"]


def crazyflow_in_process(worlds: int, seconds: float = 10.0, physics_hz: int = 600) -> float:
    """crazyflow's batched simulation (CPU) of ``worlds`` drones under its state controller
    (100 Hz) on a figure-eight, physics at ``physics_hz``: drone-seconds per wall second, the JIT
    compilation excluded. The peer at its best: the set-point moves once a simulated second and
    each second is one ``step`` call (stepping it at 100 Hz from Python costs it a dispatch each
    time, about 20 ms here)."""
    import numpy as np
    from crazyflow.control import Control
    from crazyflow.sim import Sim

    sim = Sim(n_worlds=worlds, control=Control.state, freq=physics_hz, state_freq=100,
              attitude_freq=physics_hz // 2, device="cpu")
    cmd = np.zeros((worlds, 1, 16))
    cmd[..., 12] = 1.0  # qw

    def fly(duration: int) -> None:
        for t in range(duration):
            cmd[..., 0], cmd[..., 1], cmd[..., 2] = 1.3 * np.sin(t), 0.65 * np.sin(2 * t), 1.5
            sim.state_control(cmd)
            sim.step(physics_hz)
        np.asarray(sim.data.states.pos)  # wait for the last step

    sim.reset()
    fly(1)  # compiles
    start = time.perf_counter()
    fly(max(1, int(seconds)))
    return worlds * max(1, int(seconds)) / (time.perf_counter() - start)


def _peer(name: str, fn, *args) -> dict:
    try:
        return {name: fn(*args)}
    except Exception as exc:  # noqa: BLE001 - a peer's failure is a line of the bench, not ours
        return {f"{name}_skipped": f"{type(exc).__name__}: {' '.join(str(exc).split())[:160]}"}


def peers(quick: bool = False) -> dict:
    """slflc beside RotorPy and crazyflow, in one run, with the ratios and the load average."""
    import os

    figures = {"load_average_before": os.getloadavg()[0],
               "slflc_flight_realtime_factor": flight_realtime_factor(2 if quick else 5),
               **slflc_batch(None if not quick else 4, 1 if quick else 2)}
    figures.update(_peer("rotorpy_realtime_factor", rotorpy_realtime_factor, 2.0 if quick else 10.0))
    for worlds in ((1, 64) if quick else (1, 64, 1024)):
        figures.update(_peer(f"crazyflow_{worlds}_worlds_drone_s_per_s", crazyflow_drone_s_per_s,
                             worlds, 1.0 if quick else 10.0))
    single = figures["slflc_flight_realtime_factor"]
    figures["batch_vs_single"] = figures["slflc_batch_drone_s_per_s"] / single
    if "rotorpy_realtime_factor" in figures:
        figures["single_vs_rotorpy"] = single / figures["rotorpy_realtime_factor"]
    largest = max((k for k in figures if k.startswith("crazyflow_") and k.endswith("_per_s")),
                  key=lambda k: int(k.split("_")[1]), default=None)
    if largest:
        figures["batch_vs_crazyflow_largest"] = figures["slflc_batch_drone_s_per_s"] / figures[largest]
    figures["load_average_after"] = os.getloadavg()[0]
    figures["machine"] = machine()
    return figures


#: the peers' table: figure -> what it measures (docs/results.md's, from ``--peers --json``)
PEER_ROWS = {
    "slflc_flight_realtime_factor": "slflc: simulated s per wall s, one 60 s 8-shape SL-FLC flight, one core",
    "slflc_batch_drone_s_per_s": "slflc: drone-seconds per wall s, `simulate_many` on every core, with the records",
    "slflc_batch_metric_columns_drone_s_per_s": "the same batch recording what a campaign row's metrics read (`columns=campaign_flight.METRIC_COLUMNS`)",
    "slflc_batch_summary_drone_s_per_s": "the same batch, summary-only (`columns=False`: no record)",
    "rotorpy_realtime_factor": "RotorPy: Multirotor (Crazyflie) + SE3Control at 100 Hz, one drone",
    "crazyflow_1_worlds_drone_s_per_s": "crazyflow 0.4 (JAX + MuJoCo, CPU): 1 world, state controller, 600 Hz physics",
    "crazyflow_64_worlds_drone_s_per_s": "crazyflow: 64 worlds, drone-seconds per wall s",
    "crazyflow_1024_worlds_drone_s_per_s": "crazyflow: 1,024 worlds, drone-seconds per wall s",
    "batch_vs_single": "slflc's batch against its one flight",
    "single_vs_rotorpy": "slflc's one flight against RotorPy",
    "batch_vs_crazyflow_largest": "slflc's batch against crazyflow's largest batch",
}


def saved_peers(path) -> dict:
    """The figures of a saved ``slflc bench --peers --json`` run (its last line)."""
    from slflc.core.errors import InputError

    with open(path) as f:
        lines = f.read().strip().splitlines()
    try:
        figures = json.loads(lines[-1]) if lines else None
    except ValueError:
        figures = None
    if not isinstance(figures, dict) or "slflc_flight_realtime_factor" not in figures:
        raise InputError(f"--table-from: {path}: not the output of `slflc bench --peers --json`")
    return figures


def peers_table(figures: dict) -> str:
    """The Markdown table of a ``--peers`` run (a skipped peer says why)."""
    lines = ["| figure | measured | what it measures |", "| --- | --- | --- |"]
    for key, what in PEER_ROWS.items():
        if key in figures:
            value = figures[key]
            lines.append(f"| `{key}` | {value:,.0f} | {what} |" if value >= 100 else
                         f"| `{key}` | {value:.3g} | {what} |")
        elif f"{key}_skipped" in figures:
            lines.append(f"| `{key}` | skipped: {figures[key + '_skipped']} | {what} |")
    lines.append("")
    lines.append(f"{figures.get('machine', '')}; load average {figures.get('load_average_before', float('nan')):.2f} "
                 f"before, {figures.get('load_average_after', float('nan')):.2f} after.")
    return "\n".join(lines)


@click.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Fewer repetitions (for smoke tests).")
@click.option("--peers", "beside_peers", is_flag=True,
              help="slflc beside RotorPy and crazyflow (the `peers` extra), measured in the same run "
                   "with the load average; a peer not installed is one line saying so.")
@click.option("--table", "as_table", is_flag=True, help="With --peers: print the Markdown table.")
@click.option("--table-from", "table_from", type=click.Path(exists=True, dir_okay=False),
              help="Print the Markdown table of a saved `--peers --json` run and stop.")
@fail_on_value_error
def bench(as_json: bool, quick: bool, beside_peers: bool, as_table: bool, table_from) -> None:
    """Measure the speed of the core, the binding, the studies, the simulator and the campaign
    engine (with --peers: beside RotorPy and crazyflow)."""
    if table_from:
        click.echo(peers_table(saved_peers(table_from)))
        return
    if as_table and not beside_peers:
        raise click.UsageError("--table: the table is of a --peers run; add --peers")
    figures = peers(quick=quick) if beside_peers else run(quick=quick)
    if as_json:
        click.echo(json.dumps(figures))
    elif as_table and beside_peers:
        click.echo(peers_table(figures))
    else:
        for key, value in figures.items():
            click.echo(f"{key:>40}: {value:.4g}" if isinstance(value, float) else f"{key:>40}: {value}")


if __name__ == "__main__":  # the crazyflow peer, measured in a process of its own
    import sys

    if sys.argv[1:2] == ["--crazyflow"]:
        worlds, seconds, hz = int(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4])
        print(json.dumps({"drone_s_per_s": crazyflow_in_process(worlds, seconds, hz)}))
        sys.exit(0)
    sys.exit("usage: slflc bench [--peers] [--json | --table] [--quick]")
