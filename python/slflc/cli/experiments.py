"""``slflc campaign``, ``slflc tune`` and ``slflc calibrate``: many flights, on Dask, and what they fit."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

from slflc.cli.errors import ConfigurationError, FlightFailed, fail_on_value_error
from slflc.cli.options import duration_option, engine_target, out_option, scheduler_options
from slflc.scenario.schema import LAWS
from slflc.sim.status import BAD_INPUT, COMPLETED, FAILED


@click.command()
@click.argument("campaign_file", type=click.Path(dir_okay=False, path_type=Path))
@out_option("campaign", "Folder for the Parquet dataset (DIR/flights/), the report and figures.")
@scheduler_options
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def campaign(campaign_file, out_dir, scheduler, workers, serial, progress) -> None:
    """Fly a campaign (TOML): factors over any scenario key, a grid, random or Latin hypercube
    design, every flight on Dask. CAMPAIGN_FILE is a file, or the name of one shipped in
    slflc/campaigns/ (wind_map.toml, stats_mass_drop.toml, stats_wind.toml).

    Rows stream into DIR/flights/controller=LAW/part-*.parquet, one a flight: its factors,
    metrics and exit status. A rerun skips the flights already in DIR (each is identified by a
    hash of its full scenario and law). Writes DIR/report.html with a heat map of the mean error
    per controller over two factors and each law's improvement over FLC. Exits 1 if a flight
    failed, 2 if one was refused (and none failed), after writing everything.
    """
    from slflc.experiments import campaign as campaigns, campaign_spec, campaign_store
    from slflc.report.campaign_report import write_campaign_report

    spec = (campaign_spec.packaged_campaign(campaign_file.name)
            if not campaign_file.exists() and campaign_spec.is_packaged(str(campaign_file))
            else campaign_spec.load_campaign(campaign_file))
    result = campaigns.run_campaign(spec, out_dir, engine_target(scheduler, serial), workers,
                                    progress=progress)
    for note in result.notes:
        click.echo(f"note: {note}", err=True)
    rows = campaign_store.campaign_rows(spec, result.rows, result.hashes)
    page = write_campaign_report(spec, rows, out_dir, result)
    click.echo(f"{spec.name}: {result.flights} flights, {result.flown} flown on {result.engine}, "
               f"{result.skipped} already done, in {result.elapsed_s:.1f} s; of all "
               f"{len(rows)}, {int((rows['exit_code'] == FAILED).sum())} failed, "
               f"{int((rows['exit_code'] == BAD_INPUT).sum())} refused")
    click.echo(f"wrote {out_dir / campaign_store.FLIGHTS_DIR}/, {page}")
    codes = rows["exit_code"].astype(int)
    # a failure outweighs a refusal: refused points (an unstable SL-FLC) are part of many maps
    worst = FAILED if (codes == FAILED).any() else BAD_INPUT if (codes == BAD_INPUT).any() else COMPLETED
    if worst != COMPLETED:
        bad = rows[codes == worst]
        first = bad.iloc[0]
        message = (f"{len(bad)} of {len(rows)} flights {'failed' if worst == FAILED else 'refused'} "
                   f"(the first: {first.controller} #{int(first['index'])}: {first.exit_status}); "
                   f"see {page}")
        raise (FlightFailed if worst == FAILED else ConfigurationError)(message)


@click.command()
@click.argument("scenario_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--trials", type=click.IntRange(min=1, max=1_000_000), required=True,
              help="Finished trials the study should hold (a rerun resumes up to this many).")
@out_option("tune", "Folder for the study (study.db), best.toml, trials.csv, tune.json, figures.")
@click.option("--storage", default=None, metavar="URL",
              help="An Optuna RDB URL shared by several `slflc tune` processes, e.g. "
                   "postgresql+psycopg://USER@HOST/DB (default: sqlite:///DIR/study.db).")
@scheduler_options
@click.option("--seeds", type=click.IntRange(min=1, max=1000), default=3, show_default=True,
              help="Flights per trial: the scenario at this many seeds from its own.")
@click.option("--campaign", "campaign_file", type=click.Path(dir_okay=False, path_type=Path),
              help="Fly this campaign's design points per trial instead of --seeds.")
@duration_option("Seconds per flight (default: the scenario's or the campaign's).")
@click.option("--controller", "law", type=click.Choice(LAWS), default="sl_flc", show_default=True,
              help="The law to tune: its own keys (SL-FLC's learning rates, DOB-FLC's observer "
                   "bandwidth, L1's filter and predictor, INDI's filter and actuator model, FLC-I's "
                   "k_int; FLC has only its gains).")
@click.option("--gains", is_flag=True, help="Also tune k1_des and k2_des per axis (x0.5 to x2).")
@click.option("--second", type=click.Choice(sorted(["tilt", "effort"])), default=None,
              help="A second objective: the peak commanded tilt or the RMS virtual control.")
@click.option("--sampler-seed", type=click.IntRange(min=0, max=2**32 - 1), default=0,
              show_default=True, help="Seed of Optuna's TPE sampler.")
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def tune(scenario_file, trials, out_dir, storage, scheduler, workers, serial, seeds,
         campaign_file, duration, law, gains, second, sampler_seed, progress) -> None:
    """Tune a law's own parameters (default: SL-FLC's learning rates; with --gains also its
    gains) per axis with Optuna.

    The objective is the mean Euclidean error over a small campaign (the scenario at --seeds
    seeds, or --campaign's flights). Trials that the sampled-loop stability check refuses are
    pruned before flying. The first trial is the scenario's own parameters. Writes DIR/best.toml
    (a scenario `slflc simulate` flies), DIR/tune.json, DIR/trials.csv and DIR/figures/.
    """
    from slflc.experiments import campaign as campaigns, campaign_spec
    from slflc.experiments import tune as tuning
    from slflc.scenario.files import load_scenario

    scenario = load_scenario(scenario_file)
    spec = campaign_spec.load_campaign(campaign_file) if campaign_file else None
    setup = tuning.make_setup(scenario, seeds, duration, spec, gains, second, law)
    with campaigns.Engine(engine_target(scheduler, serial), workers) as engine:
        study = tuning.run_tune(setup, out_dir, trials, storage, engine, sampler_seed, progress)
    summary = json.loads((out_dir / "tune.json").read_text())
    names = summary["objectives"]
    if summary["paper"] and summary["paper"]["values"]:
        click.echo(f"scenario's parameters (trial {summary['paper']['trial']}): "
                   + ", ".join(f"{n} {v:.5f}" for n, v in zip(names, summary["paper"]["values"])))
    best = summary["best"]
    click.echo(f"best (trial {best['trial']} of {summary['trials']}; {summary['refused']} refused, "
               f"{summary['failed']} failed): "
               + ", ".join(f"{n} {v:.5f}" for n, v in zip(names, best["values"])))
    for key in setup.space:
        click.echo(f"  controller.{key} = [" + ", ".join(
            f"{best['params'][f'{key}[{i}]']:.4g}" for i in range(3)) + "]")
    if setup.gains:
        click.echo("  gain scales (x, y, z) = " + ", ".join(
            f"{best['params'][f'gain_scale_{a}']:.3f}" for a in tuning.AXES))
    click.echo(f"study {study.study_name} in {storage or f'sqlite:///{out_dir}/study.db'}; wrote "
               f"{out_dir / 'best.toml'}, {out_dir / 'tune.json'}, {out_dir / 'figures'}/")


@click.command()
@out_option("calibration", "Folder for the study, calibrated.toml, calibration.json and figures.")
@click.option("--trials", type=click.IntRange(1, 100_000), default=300, show_default=True,
              help="Optuna trials to run now (a rerun on the same folder adds to its study).")
@click.option("--sampler-seed", "sampler_seed", type=click.IntRange(min=0, max=2**32 - 1),
              default=0, show_default=True, help="Seed of Optuna's sampler (the flights' seeds "
              "are 1 and 2).")
@click.option("--storage", default=None,
              help="An Optuna storage URL (default: sqlite:///DIR/calibration.db).")
@click.option("--noise-from", "noise_from", multiple=True,
              type=click.Path(exists=True, path_type=Path),
              help="Real flight logs (files or folders; PX4 ULog, ArduPilot DataFlash): the gyro "
                   "vibration and velocity noise are searched only up to the largest level they "
                   "show (repeatable).")
@fail_on_value_error
def calibrate(out_dir, trials, sampler_seed, storage, noise_from) -> None:
    """Fit the [unmodelled] dynamics so that the simulated FLC flies the paper's FLC numbers.

    Optuna searches the set-point delay, attitude-loop lag, level wander, vibration and battery
    thrust loss for the three cases' FLC mean Euclidean and |z| errors (seeds 1 and 2); SL-FLC
    is never flown. Writes DIR/calibrated.toml (an [unmodelled] table: copy it to
    python/slflc/scenario/vehicle_models/calibrated.toml to ship it as vehicle_model = "calibrated"),
    DIR/calibration.json and DIR/figures/.
    """
    from slflc.paper import calibration
    from slflc.vehicle import measured_noise

    real_bounds = {}
    if noise_from:
        real_bounds, levels, skipped = measured_noise.bounds(measured_noise.logs_in(noise_from))
        for line in skipped:
            click.echo(f"note: left out: {line}", err=True)
        for key, (value, log) in real_bounds.items():
            top = calibration.FITTED[key][1]
            click.echo(f"{key}: the largest level of {len(levels)} real flights is {value:.4g} ({log}); "
                       + ("searched up to it" if value < top else f"above the search range's {top:g}: "
                          "binds nothing"))
    result = calibration.calibrate(out_dir, trials=trials, sampler_seed=sampler_seed,
                                   storage=storage, progress=sys.stderr.isatty(),
                                   real_bounds=real_bounds)
    click.echo(f"objective {result.objective:.4f} after {result.trials} trials (idealised "
               f"{calibration.objective(result.ideal):.4f})")
    for key, value in result.parameters.items():
        click.echo(f"  {key} = {value:.4g}")
    click.echo("FLC (m): case metric paper idealised calibrated")
    for (case, metric), paper in calibration.TARGETS.items():
        click.echo(f"  {case} {metric} {paper:.4f} {result.ideal[(case, metric)]:.4f} "
                   f"{result.fitted[(case, metric)]:.4f}")
    click.echo(f"wrote {out_dir}/calibrated.toml, {out_dir}/calibration.json, {out_dir}/figures/")
