"""Running a scenario with several laws and writing what people look at: panels, data, summary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable


from slflc.sim import flight
from slflc.report import plots
from slflc.sim.response import Response, ResponseSet
from slflc.scenario.schema import LAW_LABELS, Scenario
from slflc.core.storage import replacing, write_text


def fly_all(scenario: Scenario, laws: Iterable[str] | None = None, seed: int | None = None) -> ResponseSet:
    """Fly each law through the scenario with the same seed.

    Parameters
    ----------
    scenario : Scenario
        The flight to fly.
    laws : iterable of str, optional
        The laws to fly; default: the scenario's ``controllers``.
    seed : int, optional
        Overrides the scenario's seed.

    Returns
    -------
    ResponseSet
        One response per law, in the order flown.
    """
    return flight.simulate_all(scenario, laws, seed)


def event_times(scenario: Scenario) -> list[float]:
    """The times to mark on a scenario's panels: its payload drops (s).

    Parameters
    ----------
    scenario : Scenario

    Returns
    -------
    list of float
    """
    return list(scenario.disturbances.payload_drops.times)


def summarize(responses: dict[str, Response], start: float = 0.0) -> dict:
    """The summary object of a set of flights: each law's metrics and counters.

    Parameters
    ----------
    responses : dict of str to Response
        The flights by law.
    start : float
        Time (s) from which the errors are averaged.

    Returns
    -------
    dict
        law -> :func:`slflc.sim.flight.metrics` merged with the response's ``info``; with both
        ``flc`` and ``sl_flc``, also ``improvement_pct`` (see :func:`improvement`).
    """
    return with_improvement({law: {**flight.metrics(r, start), **r.info}
                             for law, r in responses.items()})


def with_improvement(metrics: dict) -> dict:
    """``metrics`` (law -> metrics) with ``improvement_pct`` of SL-FLC over FLC added when it
    has both (see :func:`improvement`); returns it."""
    if "flc" in metrics and "sl_flc" in metrics:
        metrics["improvement_pct"] = improvement(metrics["flc"], metrics["sl_flc"])
    return metrics


def improvement(baseline: dict, learner: dict) -> dict:
    """Percent reduction of each error measure of ``learner`` against ``baseline``.

    Parameters
    ----------
    baseline, learner : dict
        Metrics with ``mean_euclidean_error_m`` and ``mean_abs_z_error_m``.

    Returns
    -------
    dict
        ``mean_euclidean_error`` and ``mean_abs_z_error``: 100 (b - l) / b, or 0 where the
        baseline's error is not positive.
    """
    result = {}
    for key in ("mean_euclidean_error_m", "mean_abs_z_error_m"):
        b, l = baseline[key], learner[key]
        result[key[: -len("_m")]] = 100.0 * (b - l) / b if b > 0 else 0.0
    return result


def write_responses(responses: dict[str, Response], path: Path) -> Path:
    """Write the flights' time series to one Parquet file (its folder made if missing).

    Parameters
    ----------
    responses : dict of str to Response
        The flights by law.
    path : pathlib.Path
        The file to write.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    with replacing(path) as tmp:
        ResponseSet(responses).to_pandas().to_parquet(tmp, index=False)
    return path


def format_table(summary: dict) -> str:
    """A plain-text table of a :func:`summarize` object, for the terminal.

    Parameters
    ----------
    summary : dict
        As returned by :func:`summarize`.

    Returns
    -------
    str
        One line per law (mean Euclidean and |z| error, exit status), then SL-FLC's improvement
        over FLC when the summary has it.
    """
    width = max([len("controller")] + [len(LAW_LABELS.get(law, law)) for law in summary])
    lines = [f"{'controller':<{width}} {'mean Euclid (m)':>16} {'mean |z| (m)':>13}  exit"]
    for law, m in summary.items():
        if law == "improvement_pct":
            continue
        lines.append(
            f"{LAW_LABELS.get(law, law):<{width}} {m['mean_euclidean_error_m']:>16.4f} "
            f"{m['mean_abs_z_error_m']:>13.4f}  {m['exit_status']}"
        )
    if "improvement_pct" in summary:
        imp = summary["improvement_pct"]
        lines.append(
            f"SL-FLC vs FLC: Euclidean {imp['mean_euclidean_error']:+.1f} %, "
            f"|z| {imp['mean_abs_z_error']:+.1f} %"
        )
    return "\n".join(lines)


def simulate_to(scenario: Scenario, out_dir: str | Path, laws: Iterable[str] | None = None) -> dict:
    """Fly, then write DIR/flight.parquet, DIR/figures/*.png and DIR/summary.json.

    Parameters
    ----------
    scenario : Scenario
        The flight to fly.
    out_dir : str or pathlib.Path
        The folder to write to.
    laws : iterable of str, optional
        The laws to fly; default: the scenario's ``controllers``.

    Returns
    -------
    dict
        What summary.json holds: ``scenario`` (its name) and ``controllers`` (see
        :func:`summarize`).
    """
    out_dir = Path(out_dir)
    responses = fly_all(scenario, laws)
    write_responses(responses, out_dir / "flight.parquet")
    plots.flight_panels(responses, out_dir / "figures", title=scenario.name, events=event_times(scenario))
    summary = {"scenario": scenario.name, "controllers": summarize(responses)}
    write_text(out_dir / "summary.json", json.dumps(summary, indent=2))
    return summary
