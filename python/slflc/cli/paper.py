"""``slflc reproduce``: the paper's studies, their report and summary."""

from __future__ import annotations

from pathlib import Path

import click

from slflc.cli.errors import fail_on_value_error
from slflc.cli.options import out_option
from slflc.paper.case_studies import CASES
from slflc.paper.reproduce import SECTIONS
from slflc.scenario.schema import LAWS


@click.command()
@out_option("results", "Folder for figures, data, summary.")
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
    from slflc.report import runs
    from slflc.paper import reproduce as study
    from slflc.paper import second_order

    summary = study.reproduce(out_dir, only or SECTIONS, workers=workers, progress=progress)
    if "second_order" in summary:
        click.echo("Section IV, second-order example (Fig. 2):")
        click.echo(second_order.format_table(summary["second_order"]))
    for case in ("case_I", "case_II", "case_III"):
        if case in summary:
            click.echo(f"\n{case} (seed 1's flights; the report compares the laws over seeds):")
            click.echo(runs.format_table(summary[case]))
    click.echo(f"\nfinished in {summary['elapsed_s']:.1f} s; wrote {out_dir / 'report.html'}, "
               f"{out_dir / 'report.md'}, {out_dir / 'summary.json'}")


@click.command()
@out_option("baselines", "Folder for the studies, baselines.json and tuned_baselines.toml.")
@click.option("--trials", type=click.IntRange(1, 10_000), default=None,
              help="Optuna trials per law, case and vehicle model (the same for every law; "
                   "default: the shipped table's).")
@click.option("--controller", "laws", multiple=True, type=click.Choice(LAWS),
              help="Laws to tune (repeatable; default: every law of the cases).")
@click.option("--case", "cases", multiple=True, type=click.Choice(tuple(CASES)),
              help="Cases to tune on (repeatable; default: all three).")
@click.option("--workers", type=click.IntRange(min=1, max=256), default=None,
              help="Processes to use (default: all cores).")
@click.option("--progress/--no-progress", default=True, show_default=True)
@fail_on_value_error
def baselines(out_dir: Path, trials, laws, cases, workers, progress) -> None:
    """Tune every law with the same budget on each case and vehicle (idealised, calibrated).

    The same number of Optuna trials, seeds and objective for every law: its gains and its own
    keys (SL-FLC's learning rates, DOB-FLC's observer bandwidth, ...). Writes
    DIR/tuned_baselines.toml (copy it to python/slflc/paper/ to ship it: `slflc reproduce` then
    flies every law with its tuned keys beside its default ones), DIR/baselines.json and each
    study under DIR/MODEL/CASE/LAW/.
    """
    from slflc.paper import baselines as fair

    result = fair.tune_baselines(out_dir, trials or fair.TRIALS, laws or None, cases or None,
                                 workers=workers, progress=progress)
    for model, by_case in result.items():
        for case, by_law in by_case.items():
            for law, entry in by_law.items():
                if "failing" in entry:
                    click.echo(f"{model} {case} {law}: no trial completed ({entry['failing']})")
                else:
                    default = entry["default_objective_m"]
                    click.echo(f"{model} {case} {law}: {entry['objective_m']:.4f} m tuned, "
                               + (f"{default:.4f} m default" if default is not None
                                  else "the default gains fail"))
    click.echo(f"wrote {out_dir / fair.SHIPPED}, {out_dir / 'baselines.json'}")
