"""A campaign's report (DIR/report.html and DIR/report.md): robustness maps per controller.

For two factors (the campaign's ``[report] axes``, else its first two factors with more than one
value) each controller gets a heat map of the mean Euclidean error over the grid of those
factors, averaged over every other factor (seeds included); each law other than FLC also gets the
map of its improvement over FLC on the same cells, 100 (FLC - law) / FLC. A factor with more than
:data:`MAX_LEVELS` distinct values (a random or Latin hypercube design) is cut into that many
equal bins.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slflc.report.flight_report import Report
from slflc.scenario.schema import LAW_LABELS
from slflc.report.plots import save_fitted

if TYPE_CHECKING:
    import pandas as pd

MAX_LEVELS = 8
VALUE = "mean_euclidean_error_m"


def _numeric(series: pd.Series) -> bool:
    import pandas as pd  # here: `slflc --help` need not import pandas

    return pd.api.types.is_numeric_dtype(series)


def report_axes(campaign, rows: pd.DataFrame) -> list[str]:
    """The factors the maps are drawn over: ``[report] axes``, else the first two that vary."""
    if campaign.report_axes:
        return list(campaign.report_axes)
    varying = [f.path for f in campaign.factors if f.path in rows and rows[f.path].nunique() > 1]
    return varying[:2]


def _levels(series: pd.Series) -> pd.Series:
    import pandas as pd

    if _numeric(series) and series.nunique() > MAX_LEVELS:
        cut = pd.cut(series, MAX_LEVELS)
        return cut.apply(lambda iv: round(float(iv.mid), 4)).astype(float)
    return series


def cell_means(rows: pd.DataFrame, axes: list[str], value: str = VALUE) -> dict[str, pd.DataFrame]:
    """controller -> a table of the mean of ``value`` per cell (rows: the second axis, columns:
    the first), over the completed flights."""
    ok = rows[rows["exit_code"] == 0].copy()
    if not len(axes):
        ok["_"] = "all"
        axes = ["_"]
    for a in axes:
        ok[a] = _levels(ok[a])
    out = {}
    for law, frame in ok.groupby("controller", sort=False):
        if len(axes) == 1:
            table = frame.groupby(axes[0])[value].mean().to_frame().T
            table.index = [""]
        else:
            table = frame.pivot_table(index=axes[1], columns=axes[0], values=value, aggfunc="mean")
        out[law] = table.sort_index().sort_index(axis=1)
    return out


def _heat_map(table: pd.DataFrame, title: str, xlabel: str, ylabel: str, path: Path,
              unit: str, diverging: bool = False) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = table.to_numpy(dtype=float)
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * max(2, data.shape[1]), 1.4 + 0.6 * max(2, data.shape[0])))
    if diverging:
        lim = np.nanmax(np.abs(data)) if np.isfinite(data).any() else 1.0
        image = ax.imshow(data, cmap="RdBu", vmin=-lim, vmax=lim, aspect="auto", origin="lower")
    else:
        image = ax.imshow(data, cmap="viridis", aspect="auto", origin="lower")
    ax.set_xticks(range(data.shape[1]), [f"{c:g}" if isinstance(c, float) else str(c) for c in table.columns],
                  rotation=45 if data.shape[1] > 5 else 0)
    ax.set_yticks(range(data.shape[0]), [f"{c:g}" if isinstance(c, float) else str(c) for c in table.index])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    for (i, j), v in np.ndenumerate(data):
        if np.isfinite(v):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7,
                    color="black" if diverging else "white")
    fig.colorbar(image, ax=ax, label=unit)
    ax.set_title(title, fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_fitted(fig, path, dpi=110)
    plt.close(fig)
    return path


def write_campaign_report(campaign, rows: pd.DataFrame, out_dir: Path, result=None) -> Path:
    """Write DIR/report.html, DIR/report.md and the maps under DIR/figures/; return the HTML's path."""
    out_dir = Path(out_dir)
    rep = Report(f"slflc campaign {campaign.name}")
    intro = (f"{len(rows)} flights ({campaign.design} design over "
             f"{', '.join(f'`{f.path}`' for f in campaign.factors) or 'no factors'}; controllers "
             f"{', '.join(campaign.controllers)}) from `{campaign.source}`.")
    if result is not None:
        intro += (f" This run flew {result.flown} ({result.skipped} were already done) on "
                  f"{result.engine} in {result.elapsed_s:.1f} s.")
    if campaign.description:
        intro = campaign.description + " " + intro
    rep.paragraph(intro)

    _flights_section(rep, campaign, rows)
    _maps_section(rep, campaign, rows, out_dir / "figures")
    rep.paragraph(f"Every row is in `{out_dir / 'flights'}` (Parquet, partitioned by controller).")
    rep.write(out_dir)
    return out_dir / "report.html"


def _flights_section(rep: Report, campaign, rows: pd.DataFrame) -> None:
    """Each law's completed, failed and refused flights and its errors; the first failures."""
    import pandas as pd

    status = rows.groupby("controller")["exit_code"].agg(
        completed=lambda c: int((c == 0).sum()), failed=lambda c: int((c == 1).sum()),
        refused=lambda c: int((c == 2).sum()))
    summary = rows[rows["exit_code"] == 0].groupby("controller")[VALUE].agg(["mean", "median", "max"])
    table_rows = []
    for law in campaign.controllers:
        if law not in status.index:
            continue
        s = summary.loc[law] if law in summary.index else pd.Series({"mean": None, "median": None, "max": None})
        table_rows.append([LAW_LABELS.get(law, law), int(status.loc[law, "completed"]),
                           int(status.loc[law, "failed"]), int(status.loc[law, "refused"]),
                           s["mean"], s["median"], s["max"]])
    rep.heading("Flights")
    rep.table(["controller", "completed", "failed", "refused", "mean of mean Euclid (m)",
               "median (m)", "max (m)"], table_rows)
    bad = rows[rows["exit_code"] != 0]
    if len(bad):
        rep.paragraph("Flights that did not complete (first 10):")
        rep.table(["controller", "index", "exit status"],
                  [[r.controller, int(r.index), r.exit_status] for r in bad.head(10).itertuples()])


def _maps_section(rep: Report, campaign, rows: pd.DataFrame, figures: Path) -> None:
    """The mean error per law over the report's axes, and each law's improvement over FLC."""
    axes = report_axes(campaign, rows)
    means = cell_means(rows, axes)
    xlabel = axes[0] if axes else ""
    ylabel = axes[1] if len(axes) > 1 else ""
    rep.heading("Mean Euclidean error per controller")
    rep.paragraph("Each cell: the mean over the completed flights in it of the flights' mean "
                  "Euclidean error (m), averaged over every other factor.")
    paths = [_heat_map(means[law], f"{LAW_LABELS.get(law, law)}: mean Euclidean error", xlabel,
                       ylabel, figures / f"map_{law}.png", "m")
             for law in campaign.controllers if law in means]
    rep.figures(paths)
    if "flc" in means and len(means) > 1:
        rep.heading("Improvement over FLC")
        rep.paragraph("Each cell: 100 (FLC - law) / FLC of the cell means (%); positive: the law's "
                      "error is lower than FLC's on the same flights' conditions.")
        improvement = []
        for law in campaign.controllers:
            if law == "flc" or law not in means:
                continue
            flc, other = means["flc"].align(means[law])
            improvement.append(_heat_map(100.0 * (flc - other) / flc,
                                         f"{LAW_LABELS.get(law, law)} vs FLC: improvement",
                                         xlabel, ylabel, figures / f"improvement_{law}.png", "%",
                                         diverging=True))
        rep.figures(improvement)
