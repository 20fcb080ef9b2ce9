"""Running a scenario with several laws and writing what people look at: panels, data, summary."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Iterable

import pandas as pd

from slflc import flight, plots
from slflc.response import Response, ResponseSet
from slflc.scenario import LAW_LABELS, Scenario


def fly_all(scenario: Scenario, laws: Iterable[str] | None = None, seed: int | None = None) -> ResponseSet:
    """Fly each law through the scenario with the same seed."""
    return flight.simulate_all(scenario, laws, seed)


def event_times(scenario: Scenario) -> list[float]:
    return list(scenario.disturbances.payload_drops.times)


def summarize(responses: dict[str, Response], start: float = 0.0) -> dict:
    out = {law: {**flight.metrics(r, start), **r.info} for law, r in responses.items()}
    if "flc" in out and "sl_flc" in out:
        out["improvement_pct"] = improvement(out["flc"], out["sl_flc"])
    return out


def improvement(baseline: dict, learner: dict) -> dict:
    """Percent reduction of each error measure of ``learner`` against ``baseline``."""
    result = {}
    for key in ("mean_euclidean_error_m", "mean_abs_z_error_m"):
        b, l = baseline[key], learner[key]
        result[key[: -len("_m")]] = 100.0 * (b - l) / b if b > 0 else 0.0
    return result


def write_responses(responses: dict[str, Response], path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    ResponseSet(responses).to_pandas().to_parquet(path, index=False)
    return path


def format_table(summary: dict) -> str:
    lines = [f"{'controller':<10} {'mean Euclid (m)':>16} {'mean |z| (m)':>13}  exit"]
    for law, m in summary.items():
        if law == "improvement_pct":
            continue
        lines.append(
            f"{LAW_LABELS.get(law, law):<10} {m['mean_euclidean_error_m']:>16.4f} "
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
    """Fly, then write DIR/flight.parquet, DIR/figures/*.png and DIR/summary.json."""
    out_dir = Path(out_dir)
    responses = fly_all(scenario, laws)
    write_responses(responses, out_dir / "flight.parquet")
    plots.flight_panels(responses, out_dir / "figures", title=scenario.name, events=event_times(scenario))
    summary = {"scenario": scenario.name, "controllers": summarize(responses)}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary
