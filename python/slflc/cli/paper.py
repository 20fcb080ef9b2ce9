"""``slflc reproduce``: the paper's studies, their report and summary."""

from __future__ import annotations

from pathlib import Path

import click

from slflc.cli.errors import fail_on_value_error
from slflc.cli.options import out_option
from slflc.paper.reproduce import SECTIONS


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
            click.echo(f"\n{case}:")
            click.echo(runs.format_table(summary[case]))
    click.echo(f"\nfinished in {summary['elapsed_s']:.1f} s; wrote {out_dir / 'report.html'}, "
               f"{out_dir / 'report.md'}, {out_dir / 'summary.json'}")
