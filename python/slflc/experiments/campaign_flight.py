"""One campaign flight, flown on a worker: its row (factors, metrics, exit status) and the
batches a Dask task flies."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from slflc.core.errors import InputError
from slflc.core.storage import StorageError, replacing, storage_error
from slflc.experiments.campaign_spec import STEADY_STATE_WINDOW_S, Flight
from slflc.scenario.files import parse_scenario
from slflc.sim import flight
from slflc.sim.response import ResponseSet
from slflc.sim.status import BAD_INPUT, FAILED, flight_exit_code

METRICS = ("mean_euclidean_error_m", "mean_abs_z_error_m", "max_euclidean_error_m",
           "steady_state_mean_euclidean_error_m", "max_tilt_cmd_deg", "rms_virtual_control_m_s2",
           "tilt_limited_samples", "thrust_limited_samples", "mixer_saturations",
           "rejected_estimates", "sensor_faults", "final_k_x", "final_k_y", "final_k_z",
           "final_k_u", "final_k_v", "final_k_w", "final_d_hat_u", "final_d_hat_v",
           "final_d_hat_w")


#: the record's fields :func:`flight_metrics` reads: a batch whose flights keep no time series
#: records only these
METRIC_COLUMNS = (*flight.METRIC_COLUMNS, "a_cmd_x", "a_cmd_y", "a_cmd_z", "tilt_cmd", "tilt_limited",
                  "thrust_limited", *flight.GAIN_NAMES, *flight.DISTURBANCE_NAMES)


def flight_metrics(response, duration: float) -> dict:
    """A flight's row metrics: the paper's errors and the counters (see :data:`METRICS`)."""
    e = flight.euclidean_error(response)
    steady = response.time >= duration - STEADY_STATE_WINDOW_S
    a = np.vstack([response.signal(f"a_cmd_{c}") for c in "xyz"])
    row = {
        **{k: v for k, v in flight.metrics(response).items() if k != "exit_status"},
        "steady_state_mean_euclidean_error_m": float(e[steady].mean()) if steady.any() else float("nan"),
        "max_tilt_cmd_deg": float(np.degrees(np.nanmax(response.signal("tilt_cmd")))),
        "rms_virtual_control_m_s2": float(np.sqrt(np.nanmean((a**2).sum(axis=0)))),
        "tilt_limited_samples": int(np.nansum(response.signal("tilt_limited"))),
        "thrust_limited_samples": int(np.nansum(response.signal("thrust_limited"))),
    }
    for name in ("mixer_saturations", "rejected_estimates", "sensor_faults"):
        row[name] = int(response.info[name])
    for name in ("k_x", "k_y", "k_z", "k_u", "k_v", "k_w"):
        row[f"final_{name}"] = float(response.gains[response.gain_names.index(name), -1])
    for name in ("d_hat_u", "d_hat_v", "d_hat_w"):
        row[f"final_{name}"] = float(response.disturbance_estimate[response.disturbance_names.index(name), -1])
    return row


#: the key of a row whose flight flew but whose outputs could not be written (the StorageError's
#: path, reason and remedy): such a
#: row is not stored, so that the flight flies again on the next run
NOT_RECORDED = "not_recorded"


def fly(flight_spec: Flight, series_dir: str | None = None) -> dict:
    """Fly one campaign flight and return its row. Never raises: a refused configuration, a
    crash or an error in the worker is the row's ``exit_status``; a time series that cannot be
    written is no outcome of the flight but the row's :data:`NOT_RECORDED` message."""
    return fly_batch([flight_spec], series_dir)[0]


def _parsed(flight_spec: Flight):
    """The flight's scenario, or the exception that refuses it."""
    try:
        return parse_scenario(flight_spec.scenario, flight_spec.scenario["name"], law_checks=False)
    except Exception as exc:  # noqa: BLE001 - the row says what it was
        return exc


def fly_batch(batch: list[Flight], series_dir: str | None = None, threads: int = 1) -> list[dict]:
    """:func:`fly` for each flight of ``batch``, the flights themselves in one call to the core
    (:func:`slflc.sim.flight.simulate_many` on ``threads`` threads): one Dask task a batch.
    Each row's ``flight_s`` is its flight's own time in the core plus an equal share of the
    batch's work around it (scenarios, configurations, records, metrics): the rows' times add up
    to the batch's."""
    started = time.perf_counter()
    scenarios = [_parsed(f) for f in batch]
    runs = [(s, f.law) for s, f in zip(scenarios, batch) if not isinstance(s, Exception)]
    series = series_dir is not None and any(f.time_series for f in batch)
    flown = iter(flight.simulate_many(runs, threads, True if series else list(METRIC_COLUMNS)))
    rows = [_row(f, s if isinstance(s, Exception) else next(flown), s, series_dir)
            for f, s in zip(batch, scenarios)]
    around = (time.perf_counter() - started - sum(r["flight_s"] for r in rows)) / max(len(rows), 1)
    for row in rows:
        row["flight_s"] += around
    return rows


def _row(flight_spec: Flight, outcome, scenario, series_dir: str | None) -> dict:
    """The row of a flown (or refused) flight: its factors, metrics, exit status and its own
    time in the core (``flight_s``; :func:`fly_batch` adds its share of the rest)."""
    row = {"hash": flight_spec.hash, "index": flight_spec.index, "controller": flight_spec.law,
           **{k: _cell(v) for k, v in flight_spec.factors.items()}, **flight_spec.tags}
    metrics = dict.fromkeys(METRICS, float("nan"))
    response = None
    try:
        if isinstance(outcome, Exception):
            raise outcome
        response = outcome
        metrics.update(flight_metrics(response, scenario.duration))
        status = response.exit_status
        code = flight_exit_code(status)
    except InputError as exc:
        status, code = f"refused: {' '.join(str(exc).split())}", BAD_INPUT
    except Exception as exc:  # a bug in a worker: recorded, the campaign goes on
        status, code = f"error: {type(exc).__name__}: {' '.join(str(exc).split())}", FAILED
    row.update(metrics)
    for k in METRICS:
        if k.endswith("_samples") or k in ("mixer_saturations", "rejected_estimates", "sensor_faults"):
            row[k] = float(row[k])  # one type a column, NaN for a flight that did not fly
    row["exit_status"] = status
    row["exit_code"] = code
    if series_dir is not None and flight_spec.time_series and response is not None:
        _write_series(row, flight_spec, response, series_dir)
    row["flight_s"] = 0.0 if response is None else response.info.get("wall_s", 0.0)
    return row


def _write_series(row: dict, flight_spec: Flight, response, series_dir: str) -> None:
    path = Path(series_dir) / f"{flight_spec.hash}.parquet"
    try:
        with replacing(path) as tmp:
            ResponseSet({flight_spec.law: response}).to_pandas().to_parquet(tmp, index=False)
    except Exception as exc:  # noqa: BLE001 - Arrow's own errors too: still not the flight's
        error = exc if isinstance(exc, StorageError) else storage_error(exc, path)
        row[NOT_RECORDED] = (error.path, error.reason, error.remedy)


def batch_size(flights: int, workers: int, target: int = 8, largest: int = 32) -> int:
    """Flights a task: about ``target`` tasks a worker (at most ``largest`` flights a task);
    fewer, longer tasks cost less scheduling, more keep the workers busy at the end."""
    return max(1, min(largest, math.ceil(flights / (workers * target))))


def batches(flights: list[Flight], workers: int, target: int = 8, largest: int = 32) -> list[list[Flight]]:
    """``flights`` cut into tasks of :func:`batch_size`, in order."""
    if not flights:
        return []
    size = batch_size(len(flights), workers, target, largest)
    return [flights[i:i + size] for i in range(0, len(flights), size)]


def _cell(value):
    """A factor's value as a Parquet cell: numbers and strings as they are, lists as JSON."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int):
        return float(value)
    if isinstance(value, (float, str)):
        return value
    return json.dumps(value)
