"""The ``slflc`` command line."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import click

SECTIONS = ("second-order", "cases", "statistics")


class ConfigurationError(click.ClickException):
    """A one-line error about the user's configuration; exits with code 2."""

    exit_code = 2

    def show(self, file=None) -> None:
        click.echo(f"error: {self.message}", err=True)


def fail_on_value_error(fn):
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except ValueError as exc:
            raise ConfigurationError(str(exc).splitlines()[0]) from None

    return wrapper


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="slflc")
def main() -> None:
    """SL-FLC: simple-learning feedback-linearisation control for aerial robots."""


@main.command()
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("results"), show_default=True, help="Folder for figures, data, summary.")
@click.option("--only", type=click.Choice(SECTIONS), multiple=True,
              help="Run only these studies (repeatable). Default: all.")
@click.option("--workers", type=click.IntRange(min=1, max=256), default=None,
              help="Processes to use (default: all cores).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def reproduce(out_dir: Path, only: tuple[str, ...], workers: int | None, progress: bool) -> None:
    """Reproduce the paper's studies: Section IV, Cases I-III and their statistics.

    Writes DIR/report.html (self-contained), DIR/report.md, DIR/summary.json, the figures under
    DIR/figures/ and every time series under DIR/data/ (Parquet).
    """
    from slflc import runs
    from slflc.studies import reproduce as study
    from slflc.studies import second_order

    summary = study.reproduce(out_dir, only or SECTIONS, workers=workers, progress=progress)
    if "second_order" in summary:
        click.echo("Section IV, second-order example (Fig. 2):")
        click.echo(second_order.format_table(summary["second_order"]))
    for case in ("case_I", "case_II", "case_III"):
        if case in summary:
            click.echo(f"\n{case}:")
            click.echo(runs.format_table(summary[case]))
    click.echo(f"\nfinished in {summary['elapsed_s']:.1f} s; wrote {out_dir / 'report.html'}, "
               f"{out_dir / 'report.md'}, {out_dir / 'summary.json'}")


@main.command()
@click.argument("scenario_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--controller", "laws", multiple=True,
              type=click.Choice(["flc", "flc_i", "sl_flc", "dob_flc"]),
              help="Laws to fly (repeatable). Default: the scenario's list.")
@click.option("--trajectory", type=click.Choice(["hover", "figure_eight", "circle_ground", "vertical_sine"]),
              help="Override the scenario's trajectory kind.")
@click.option("--time", "duration", type=click.FloatRange(min=0.01, max=36000), help="Flight time (s).")
@click.option("--seed", type=click.IntRange(min=0), help="Seed of noise and turbulence.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path),
              default=Path("flight"), show_default=True)
@fail_on_value_error
def simulate(scenario_file, laws, trajectory, duration, seed, out_dir) -> None:
    """Fly the simulated tricopter through a scenario (TOML) or the default 8-shape.

    Writes DIR/flight.parquet (every signal of every law), DIR/figures/*.png (the paper's panel
    set) and DIR/summary.json (mean Euclidean and |z| errors).
    """
    from slflc import runs
    from slflc.scenario import Scenario, load_scenario, parse_scenario

    scenario = load_scenario(scenario_file) if scenario_file else Scenario()
    overrides = scenario.model_dump()
    if trajectory:
        overrides["trajectory"]["kind"] = trajectory
    if duration:
        overrides["duration"] = duration
    if seed is not None:
        overrides["seed"] = seed
    scenario = parse_scenario(overrides, str(scenario_file or "scenario"))
    summary = runs.simulate_to(scenario, out_dir, laws or None)
    click.echo(f"{scenario.name}: {scenario.trajectory.kind}, {scenario.duration:g} s")
    click.echo(runs.format_table(summary["controllers"]))
    click.echo(f"wrote {out_dir}/flight.parquet, {out_dir}/figures/, {out_dir}/summary.json")


@main.command()
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--quick", is_flag=True, help="Fewer repetitions (for smoke tests).")
def bench(as_json: bool, quick: bool) -> None:
    """Measure the speed of the core, the binding and the studies."""
    from slflc import bench as benchmarks

    figures = benchmarks.run(quick=quick)
    if as_json:
        click.echo(json.dumps(figures))
    else:
        for key, value in figures.items():
            click.echo(f"{key:>24}: {value:.4g}" if isinstance(value, float) else f"{key:>24}: {value}")


if __name__ == "__main__":
    sys.exit(main())
