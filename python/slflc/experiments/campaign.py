"""Campaigns: many flights over factors of a scenario, run on Dask, one Parquet row a flight.

A campaign file (TOML) names a base scenario, fixed changes to it, the factors to vary (any
scenario key, as a dotted path) and a design that expands them into flights::

    name = "wind_map"
    scenario = "case_III_wind.toml"        # beside this file, else a packaged scenario
    controllers = ["flc", "sl_flc"]        # default: the scenario's

    [set]                                  # fixed changes (scenario keys)
    duration = 20.0

    [design]
    kind = "grid"                          # grid, random, lhs or zip
    # size = 20                            # random and lhs
    # seed = 0                             # random and lhs: the design's own seed

    [factors."disturbances.wind.fans.speed_at_origin"]
    values = [3.5, 4.5, 5.5]
    [factors.seed]
    values = [1, 2]
    [factors."controller.disturbance_learning_rates"]
    low = 0.1                              # a range: `levels` points for grid, sampled otherwise
    high = 0.8
    levels = 3

A path's segment that holds a list of tables (``disturbances.wind.fans``) sets every element
unless indexed (``fans[0]``); a per-axis key set to a number sets every axis unless indexed
(``controller.position_learning_rates[2]``).

Each flight is a resolved scenario and a law; its hash (SHA-256 of both, and of what the row
records) identifies it, so that a rerun skips the flights already in DIR. The flights run in
this process, on an embedded :class:`distributed.LocalCluster`, or on an existing Dask scheduler;
a flight's row depends only on its scenario and seed, wherever it flies.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import re
import sys
import time
import uuid
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from slflc.core.errors import InputError
from slflc.core.storage import StorageError, remove_temporaries, replacing, storage_error, write_text
from slflc.scenario.schema import LAWS, ScenarioError
from slflc.scenario.files import load_scenario, parse_scenario
from slflc.sim import flight
from slflc.sim.status import BAD_INPUT, FAILED, flight_exit_code
from slflc.sim.response import ResponseSet

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DESIGNS = ("grid", "random", "lhs", "zip")
#: how the metrics are computed: part of every flight's hash (bump it when a metric changes)
ROW_VERSION = 1
STEADY_STATE_WINDOW_S = 8.0
FLIGHTS_DIR = "flights"
_TOP_KEYS = {"name", "description", "scenario", "controllers", "set", "design", "factors",
             "tags", "output", "report"}
_FACTOR_KEYS = {"values", "low", "high", "levels", "integer", "log"}
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\[(\d+)\])?$")


# ---- scenario paths ---------------------------------------------------------------------------

def _segments(path: str) -> list[tuple[str, int | None]]:
    out = []
    for part in path.split("."):
        m = _SEGMENT.match(part)
        if not m:
            raise InputError(f"{path}: not a scenario key (a dotted path such as "
                             "controller.position_learning_rates[2])")
        out.append((m.group(1), None if m.group(2) is None else int(m.group(2))))
    return out


def set_path(data: dict, path: str, value) -> None:
    """Set the scenario key ``path`` (dotted, with optional ``[i]``) in ``data``, a scenario as
    :meth:`Scenario.model_dump` gives it (every key present), in place.

    Raises
    ------
    InputError
        For a key the scenario does not have (naming it), an index out of range or a list of
        tables that is empty in the base scenario.
    """
    segments = _segments(path)
    targets = [data]
    for depth, (key, index) in enumerate(segments):
        last = depth == len(segments) - 1
        where = ".".join(f"{k}" + (f"[{i}]" if i is not None else "") for k, i in segments[:depth + 1])
        next_targets = []
        for target in targets:
            if not isinstance(target, dict) or key not in target:
                raise InputError(f"{where}: unknown key")
            current = target[key]
            if last:
                if index is not None:
                    if not isinstance(current, (list, tuple)) or index >= len(current):
                        raise InputError(f"{where}: index out of range (the key has "
                                         f"{len(current) if isinstance(current, (list, tuple)) else 'no'} "
                                         "entries)")
                    items = list(current)
                    items[index] = value
                    target[key] = items
                elif (isinstance(current, (list, tuple)) and current
                      and not isinstance(current[0], dict) and not isinstance(value, (list, tuple))):
                    target[key] = [value] * len(current)  # one number for every axis
                else:
                    target[key] = value
                continue
            if isinstance(current, list) and (not current or isinstance(current[0], dict)):
                if index is not None:
                    if index >= len(current):
                        raise InputError(f"{where}: index out of range ({len(current)} entries)")
                    next_targets.append(current[index])
                elif not current:
                    raise InputError(f"{where}: the base scenario has none to set")
                else:
                    next_targets.extend(current)
            elif index is not None:
                raise InputError(f"{where}: not a list")
            else:
                next_targets.append(current)
        targets = next_targets


# ---- the campaign file ------------------------------------------------------------------------

@dataclass
class Factor:
    """One factor: a scenario key and its levels (``values``) or range (``low``, ``high``)."""

    path: str
    values: list | None = None
    low: float | None = None
    high: float | None = None
    levels: int | None = None
    integer: bool = False
    log: bool = False

    def grid_levels(self) -> list:
        if self.values is not None:
            return list(self.values)
        if self.log:
            points = np.geomspace(self.low, self.high, self.levels)
        else:
            points = np.linspace(self.low, self.high, self.levels)
        return [self._cast(float(p)) for p in points]

    def from_unit(self, u: float):
        """The level at ``u`` in [0, 1): an index into ``values`` or a point of the range."""
        if self.values is not None:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        if self.log:
            point = math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        else:
            point = self.low + u * (self.high - self.low)
        return self._cast(point)

    def _cast(self, x: float):
        return int(round(x)) if self.integer else x


@dataclass
class Campaign:
    """A parsed, validated campaign file."""

    name: str
    source: str
    base: dict                      # the base scenario with [set] applied (model_dump)
    controllers: list[str]
    factors: list[Factor]
    design: str = "grid"
    size: int | None = None
    design_seed: int = 0
    time_series: bool = False
    report_axes: list[str] = field(default_factory=list)
    description: str = ""
    tags: dict = field(default_factory=dict)  # zip designs: labels a row carries, one a point


@dataclass(frozen=True)
class Flight:
    """One flight of a campaign: its factors' values, the law and the resolved scenario."""

    index: int
    law: str
    factors: dict
    scenario: dict
    hash: str
    time_series: bool = False
    tags: dict = field(default_factory=dict)


def _err(source: str, where: str, message: str) -> InputError:
    return InputError(f"{source}: {where}: {message}")


def _resolve_scenario(value, campaign_path: Path | None, source: str) -> Path:
    if not isinstance(value, str) or not value:
        raise _err(source, "scenario", "must name a scenario file (a string)")
    if campaign_path is not None:
        beside = (campaign_path.parent / value)
        if beside.is_file():
            return beside
    packaged = resources.files("slflc") / "scenarios" / value
    if packaged.is_file():
        with resources.as_file(packaged) as p:
            return Path(p)
    if Path(value).is_file():
        return Path(value)
    raise _err(source, "scenario", f"no such file {value!r} (beside the campaign file or "
               "among the packaged scenarios)")


def _number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _parse_factor(path: str, spec, source: str) -> Factor:
    where = f"factors.{path}"
    if not isinstance(spec, dict):
        raise _err(source, where, "must be a table with `values` or `low` and `high`")
    unknown = set(spec) - _FACTOR_KEYS
    if unknown:
        raise _err(source, f"{where}.{sorted(unknown)[0]}", "unknown key (allowed: "
                   + ", ".join(sorted(_FACTOR_KEYS)) + ")")
    f = Factor(path, integer=bool(spec.get("integer", False)), log=bool(spec.get("log", False)))
    if "values" in spec:
        if any(k in spec for k in ("low", "high", "levels")):
            raise _err(source, where, "give either `values` or `low` and `high`, not both")
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise _err(source, f"{where}.values", "must be a non-empty list")
        f.values = values
        return f
    if "low" not in spec or "high" not in spec:
        raise _err(source, where, "needs `values`, or `low` and `high`")
    low, high = spec["low"], spec["high"]
    if not (_number(low) and _number(high)):
        raise _err(source, where, "low and high must be finite numbers")
    if not low < high:
        raise _err(source, f"{where}.high", f"must exceed low ({low!r}) (got {high!r})")
    if f.log and low <= 0:
        raise _err(source, f"{where}.low", f"must be > 0 for a log range (got {low!r})")
    f.low, f.high = float(low), float(high)
    levels = spec.get("levels")
    if levels is not None and (not isinstance(levels, int) or isinstance(levels, bool)
                               or not 2 <= levels <= 10_000):
        raise _err(source, f"{where}.levels", f"must be an integer in [2, 10000] (got {levels!r})")
    f.levels = levels
    return f


def parse_campaign(data: dict, source: str = "campaign", path: Path | None = None) -> Campaign:
    """Validate a campaign's tables (as TOML gives them).

    Every factor's key is checked against the scenario's schema and every one of its levels (a
    range: both ends) against the key's range, so that a bad campaign fails before any flight,
    with one line naming ``factors.KEY``.

    Raises
    ------
    InputError
        One line: ``SOURCE: field: message``.
    """
    unknown = set(data) - _TOP_KEYS
    if unknown:
        raise _err(source, sorted(unknown)[0], "unknown key (allowed: " + ", ".join(sorted(_TOP_KEYS)) + ")")
    base = _parse_base(data, source, path)
    controllers = _parse_controllers(data, base, source)
    kind, size, design_seed = _parse_design(data, source)
    factors = _parse_factors(data, base, kind, source)
    tags = _parse_tags(data, factors, kind, source)
    time_series, axes = _parse_output(data, factors, source)
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise _err(source, "name", "must be a string")
    return Campaign(name=name, source=source, base=base, controllers=list(controllers),
                    factors=factors, design=kind, size=size, design_seed=design_seed,
                    time_series=time_series, report_axes=axes,
                    description=str(data.get("description", "")), tags=tags)


def _parse_base(data: dict, source: str, path: Path | None) -> dict:
    """The campaign's scenario with its ``set`` table applied, validated (as a dict)."""
    scenario_file = _resolve_scenario(data.get("scenario"), path, source)
    base = load_scenario(scenario_file, law_checks=False).model_dump()
    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        raise _err(source, "set", "must be a table of scenario keys")
    for key, value in _flatten(fixed):
        try:
            set_path(base, key, value)
        except InputError as exc:
            raise InputError(f"{source}: set.{exc}") from None
    try:
        base = parse_scenario(base, f"{source}: set", law_checks=False).model_dump()
    except ScenarioError as exc:
        raise InputError(str(exc)) from None
    return base


def _parse_controllers(data: dict, base: dict, source: str) -> list:
    controllers = data.get("controllers", base["controllers"])
    if (not isinstance(controllers, list) or not controllers
            or any(c not in LAWS for c in controllers)):
        raise _err(source, "controllers", "must list some of " + ", ".join(LAWS)
                   + f" (got {controllers!r})")
    return controllers


def _parse_design(data: dict, source: str) -> tuple[str, int | None, int]:
    """The design's kind, size and seed."""
    design = data.get("design", {})
    if not isinstance(design, dict):
        raise _err(source, "design", "must be a table")
    bad = set(design) - {"kind", "size", "seed"}
    if bad:
        raise _err(source, f"design.{sorted(bad)[0]}", "unknown key (allowed: kind, size, seed)")
    kind = design.get("kind", "grid")
    if kind not in DESIGNS:
        raise _err(source, "design.kind", f"must be one of {', '.join(DESIGNS)} (got {kind!r})")
    size = design.get("size")
    if kind in ("random", "lhs"):
        if not isinstance(size, int) or isinstance(size, bool) or not 1 <= size <= 1_000_000:
            raise _err(source, "design.size", f"must be an integer in [1, 1000000] for a {kind} "
                       f"design (got {size!r})")
    elif size is not None:
        raise _err(source, "design.size", "only random and lhs designs take a size")
    design_seed = design.get("seed", 0)
    if not isinstance(design_seed, int) or isinstance(design_seed, bool) or design_seed < 0:
        raise _err(source, "design.seed", f"must be an integer >= 0 (got {design_seed!r})")
    return kind, size, design_seed


def _parse_factors(data: dict, base: dict, kind: str, source: str) -> list:
    """The factors, each level (a range: both ends) checked against its key's range."""
    raw = data.get("factors", {})
    if not isinstance(raw, dict):
        raise _err(source, "factors", "must be a table of scenario keys")
    factors = [_parse_factor(p, s, source) for p, s in raw.items()]
    for f in factors:
        if f.path in ("controllers", "name"):
            raise _err(source, f"factors.{f.path}", "not a factor: list the laws in the "
                       "campaign's `controllers`")
        if kind == "grid" and f.values is None and f.levels is None:
            raise _err(source, f"factors.{f.path}.levels", "a range in a grid design needs levels")
        if kind == "zip" and f.values is None:
            raise _err(source, f"factors.{f.path}", "a zip design needs values")
    if kind == "zip" and len({len(f.values) for f in factors}) > 1:
        raise _err(source, "factors", "a zip design needs as many values in every factor")
    for f in factors:
        probes = f.values if f.values is not None else [f._cast(f.low), f._cast(f.high)]
        for value in probes:
            trial = copy.deepcopy(base)
            try:
                set_path(trial, f.path, value)
            except InputError as exc:
                raise InputError(f"{source}: factors.{exc}") from None
            try:
                parse_scenario(trial, "", law_checks=False)
            except ScenarioError as exc:
                raise InputError(f"{source}: factors.{f.path}: {str(exc).split(': ', 1)[1]}") from None
    return factors


def _parse_tags(data: dict, factors: list, kind: str, source: str) -> dict:
    tags = data.get("tags", {})
    if tags and kind != "zip":
        raise _err(source, "tags", "only a zip design takes tags (one value a point)")
    if not isinstance(tags, dict):
        raise _err(source, "tags", "must be a table of lists")
    points = len(factors[0].values) if factors and kind == "zip" else None
    for tag, values in tags.items():
        if tag in {f.path for f in factors} or tag in ("hash", "index", "controller"):
            raise _err(source, f"tags.{tag}", "is already a column of the rows")
        if (not isinstance(values, list) or len(values) != points
                or not all(isinstance(v, (str, int, float)) and not isinstance(v, bool) for v in values)):
            raise _err(source, f"tags.{tag}", f"must list {points} strings or numbers, one a point")
    return tags


def _parse_output(data: dict, factors: list, source: str) -> tuple[bool, list]:
    """``output.time_series`` and the report's axes."""
    output = data.get("output", {})
    if not isinstance(output, dict) or set(output) - {"time_series"}:
        raise _err(source, "output", "may hold only time_series (true or false)")
    time_series = output.get("time_series", False)
    if not isinstance(time_series, bool):
        raise _err(source, "output.time_series", f"must be true or false (got {time_series!r})")
    report = data.get("report", {})
    axes = report.get("axes", []) if isinstance(report, dict) else None
    names = [f.path for f in factors]
    if axes is None or not isinstance(axes, list) or len(axes) > 2 or any(a not in names for a in axes):
        raise _err(source, "report.axes", "must list up to two of the factors ("
                   + ", ".join(names) + ")")
    return time_series, axes


def _flatten(table: dict, prefix: str = ""):
    """(dotted key, value) pairs of a TOML table; a table value nests, any other is a leaf."""
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            yield from _flatten(value, path + ".")
        else:
            yield path, value


def load_campaign(path: str | Path) -> Campaign:
    """The campaign of the TOML file ``path`` (see :func:`parse_campaign`)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({' '.join(str(exc).split())})") from None
    return parse_campaign(data, str(path), path)


def is_packaged(name: str) -> bool:
    """Whether ``name`` (a bare file name) is a campaign file shipped in ``slflc/campaigns/``."""
    return "/" not in name and (resources.files("slflc") / "campaigns" / name).is_file()


def packaged_campaign(name: str) -> Campaign:
    """A campaign file shipped in ``slflc/campaigns/``."""
    with resources.as_file(resources.files("slflc") / "campaigns" / name) as p:
        return load_campaign(p)


# ---- expansion --------------------------------------------------------------------------------

MAX_POINTS = 1_000_000  # design points of a campaign (a random or lhs size is capped the same)


def design_size(campaign: Campaign) -> int:
    """How many points the design has, without expanding it.

    Raises
    ------
    InputError
        For a grid over :data:`MAX_POINTS`.
    """
    factors = campaign.factors
    if not factors:
        return 1
    if campaign.design == "grid":
        points = math.prod(len(f.grid_levels()) for f in factors)
        if points > MAX_POINTS:
            raise InputError(f"{campaign.source}: design: a grid of {points:.3g} points exceeds "
                             f"{MAX_POINTS:,}; use fewer levels or a random or lhs design")
        return points
    if campaign.design == "zip":
        return len(factors[0].values)
    return campaign.size


def iter_design_points(campaign: Campaign):
    """The design's points one at a time (factor path -> value), in the design's order."""
    factors = campaign.factors
    design_size(campaign)  # a grid over the cap fails before the first point
    if not factors:
        yield {}
        return
    if campaign.design == "grid":
        for combo in itertools.product(*(f.grid_levels() for f in factors)):
            yield dict(zip([f.path for f in factors], combo))
        return
    if campaign.design == "zip":
        for i in range(len(factors[0].values)):
            yield {f.path: f.values[i] for f in factors}
        return
    if campaign.design == "random":
        rng = np.random.default_rng(campaign.design_seed)
        units = rng.random((campaign.size, len(factors)))
    else:
        from scipy.stats import qmc

        units = qmc.LatinHypercube(d=len(factors), seed=campaign.design_seed).random(campaign.size)
    for row in units:
        yield {f.path: f.from_unit(float(u)) for f, u in zip(factors, row)}


def design_points(campaign: Campaign) -> list[dict]:
    """The design's points: factor path -> value, in the design's order."""
    return list(iter_design_points(campaign))


def flight_count(campaign: Campaign) -> int:
    """How many flights the campaign has (points times laws), without expanding it."""
    return design_size(campaign) * len(campaign.controllers)


def flight_hash(scenario: dict, law: str, time_series: bool, tags: dict | None = None) -> str:
    """SHA-256 of everything that makes a flight's row: the resolved scenario, the law, the row's
    version, whether its time series is kept and its tags."""
    blob = json.dumps({"scenario": scenario, "law": law, "row_version": ROW_VERSION,
                       "steady_state_window_s": STEADY_STATE_WINDOW_S,
                       "time_series": time_series, "tags": tags or {}}, sort_keys=True, default=list)
    return hashlib.sha256(blob.encode()).hexdigest()


def iter_flights(campaign: Campaign):
    """The campaign's flights one at a time: each design point flown by each of its
    controllers (a design of a million points starts flying at once, in little memory).

    Raises
    ------
    InputError
        For a point whose scenario the schema refuses (naming the factors' values).
    """
    index = 0
    for number, point in enumerate(iter_design_points(campaign)):
        tags = {tag: values[number] for tag, values in campaign.tags.items()}
        data = copy.deepcopy(campaign.base)
        for path, value in point.items():
            set_path(data, path, value)
        try:
            resolved = parse_scenario(data, campaign.source, law_checks=False).model_dump(mode="json")
        except ScenarioError as exc:
            raise InputError(f"{exc} (at {json.dumps(point)})") from None
        for law in campaign.controllers:
            yield Flight(index, law, point, resolved,
                         flight_hash(resolved, law, campaign.time_series, tags),
                         campaign.time_series, tags)
            index += 1


def expand(campaign: Campaign) -> list[Flight]:
    """Every flight of the campaign (see :func:`iter_flights`), as a list."""
    return list(iter_flights(campaign))


# ---- one flight (runs on a worker) ------------------------------------------------------------

METRICS = ("mean_euclidean_error_m", "mean_abs_z_error_m", "max_euclidean_error_m",
           "steady_state_mean_euclidean_error_m", "max_tilt_cmd_deg", "rms_virtual_control_m_s2",
           "tilt_limited_samples", "thrust_limited_samples", "mixer_saturations",
           "rejected_estimates", "sensor_faults", "final_k_x", "final_k_y", "final_k_z",
           "final_k_u", "final_k_v", "final_k_w", "final_d_hat_u", "final_d_hat_v",
           "final_d_hat_w")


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
    flown = iter(flight.simulate_many(runs, threads))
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


# ---- the dataset ------------------------------------------------------------------------------

@dataclass
class Dataset:
    """The rows under DIR/flights/, one a hash, and what reading them found."""

    rows: object                 # a DataFrame with its controller, one row a hash
    duplicates: int = 0          # rows of a hash seen before (two writers, an old bug), dropped
    corrupt: list = field(default_factory=list)  # part files that could not be read: (path, moved to)

    def notes(self) -> list[str]:
        """One line per thing the reader did that changes what the folder says."""
        out = []
        if self.duplicates:
            out.append(f"{self.duplicates} duplicate row(s) of flights already read were ignored "
                       "(one row a flight hash)")
        for path, moved in self.corrupt:
            out.append(f"{path}: unreadable part file, " + (
                f"moved aside to {moved.name}; its flights fly again" if moved else
                "skipped (the next campaign run moves it aside and flies its flights again)"))
        return out


def read_dataset(out_dir: str | Path, quarantine: bool = False) -> Dataset:
    """Every row written under DIR/flights/, one a flight hash (the first written wins).

    A part file that cannot be read is skipped, and with ``quarantine`` (the campaign holding
    the folder's lock) renamed to ``*.corrupt`` so that its flights fly again.
    """
    import pandas as pd
    import pyarrow as pa
    import pyarrow.parquet as pq

    root = Path(out_dir) / FLIGHTS_DIR
    frames, corrupt = [], []
    for part in sorted(root.glob("controller=*/part-*.parquet"), key=lambda p: p.name):
        try:
            frame = pq.read_table(part).to_pandas()
            if "hash" not in frame.columns:
                raise ValueError("no hash column")
        except PermissionError as exc:
            raise StorageError(part, "permission denied reading it", "make it readable and rerun") from exc
        except (OSError, ValueError, TypeError, pa.ArrowException) as exc:  # a torn or foreign file
            corrupt.append((part, _quarantine(part, exc) if quarantine else None))
            continue
        frame.insert(0, "controller", part.parent.name.split("=", 1)[1])
        frames.append(frame)
    if not frames:
        return Dataset(pd.DataFrame(columns=["hash", "controller", *METRICS, "exit_status",
                                             "exit_code"]), 0, corrupt)
    rows = pd.concat(frames, ignore_index=True)
    duplicated = rows["hash"].duplicated(keep="first")
    return Dataset(rows[~duplicated].reset_index(drop=True), int(duplicated.sum()), corrupt)


def _quarantine(part: Path, exc: BaseException) -> Path:
    target = part.with_name(part.name + ".corrupt")
    try:
        os.replace(part, target)
    except OSError as err:
        raise storage_error(err, part, f" (it is unreadable: {type(exc).__name__}; move it aside "
                            "and its flights fly again)") from None
    return target


def read_rows(out_dir: str | Path):
    """Every row written under DIR/flights/ (a DataFrame; empty if none), with its controller,
    one a flight hash (see :func:`read_dataset`)."""
    return read_dataset(out_dir).rows


def done_hashes(out_dir: str | Path) -> set[str]:
    """The hashes of the flights already written under DIR."""
    return set(read_dataset(out_dir).rows["hash"])


LOCK_FILE = ".campaign.lock"


class FolderInUse(InputError):
    """Another process holds the campaign folder's lock."""


class FolderLock:
    """One writer a campaign folder: an advisory lock (``flock``) on DIR/.campaign.lock, which
    the kernel drops when its process ends however it ends (a kill -9 leaves no stale lock).
    A second campaign on the folder is a :class:`FolderInUse` naming the holder."""

    def __init__(self, out_dir: Path):
        self.path = Path(out_dir) / LOCK_FILE
        self.fd: int | None = None

    def __enter__(self):
        import fcntl

        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise storage_error(exc, self.path.parent) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise FolderInUse(f"{self.path.parent}: another slflc campaign is writing this folder "
                              f"({holder}); wait for it to end or choose another --out") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()} since {time.strftime('%Y-%m-%d %H:%M:%S')}".encode())
        self.fd = fd
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)  # closing drops the lock
            self.fd = None


class PartWriter:
    """Rows into DIR/flights/controller=LAW/part-*.parquet, a file a flush, each written to a
    hidden temporary file and renamed, so that a killed campaign leaves only whole files.

    A law whose part cannot be written keeps its rows in the buffer (the other laws' are
    written) and :meth:`flush` raises the :class:`StorageError`."""

    def __init__(self, out_dir: Path, flush_rows: int = 64, flush_s: float = 5.0):
        self.root = Path(out_dir) / FLIGHTS_DIR
        self.flush_rows, self.flush_s = flush_rows, flush_s
        self.buffer: list[dict] = []
        self.last = time.monotonic()
        self.written = 0

    def add(self, row: dict) -> None:
        self.buffer.append(row)
        if len(self.buffer) >= self.flush_rows or time.monotonic() - self.last >= self.flush_s:
            self.flush()

    def flush(self) -> None:
        import pandas as pd

        self.last = time.monotonic()
        if not self.buffer:
            return
        frame = pd.DataFrame(self.buffer)
        kept: list[dict] = []
        error: StorageError | None = None
        for law, rows in frame.groupby("controller", sort=True):
            folder = self.root / f"controller={law}"
            name = f"part-{time.time_ns():x}-{uuid.uuid4().hex[:8]}.parquet"
            try:
                with replacing(folder / name) as tmp:
                    rows.drop(columns=["controller"]).to_parquet(tmp, index=False)
            except StorageError as exc:
                error = error or StorageError(folder, exc.reason, exc.remedy)
                kept.extend(r for r in self.buffer if r["controller"] == law)
                continue
            except Exception as exc:  # noqa: BLE001 - Arrow's errors writing
                error = error or storage_error(exc, folder)
                kept.extend(r for r in self.buffer if r["controller"] == law)
                continue
            self.written += len(rows)
        self.buffer = kept
        if error is not None:
            raise error


# ---- running ----------------------------------------------------------------------------------

SCHEDULER_TIMEOUT_S = 10.0
WORKERS_TIMEOUT_S = 60.0
#: a cluster with no worker for this long (every one lost) ends the campaign: ClusterLost
NO_WORKERS_S = 60.0


class ClusterLost(InputError):
    """The cluster has had no worker for :attr:`Engine.no_workers_s`: what the user must fix
    (start workers, or fly on a LocalCluster), never a flight's outcome."""


def _connect(address: str):
    """A Client of the Dask scheduler at ``address`` with at least one worker; anything that is
    not one (a closed port, another server, a scheduler without workers) is an InputError naming
    ``--scheduler`` within the timeouts, never a hang."""
    import threading

    from distributed import Client

    result: dict = {}

    def attempt():
        try:
            client = Client(address, timeout=SCHEDULER_TIMEOUT_S)
            result["client"] = client
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
            result["ready"] = True
        except BaseException as exc:  # noqa: BLE001 - every failure becomes one line below
            result["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True)
    thread.start()
    deadline = time.monotonic() + SCHEDULER_TIMEOUT_S + 5.0
    while thread.is_alive() and "client" not in result and time.monotonic() < deadline:
        thread.join(0.1)  # connected, failed, or still trying
    if "client" in result:
        thread.join(WORKERS_TIMEOUT_S + 5.0)
    if result.get("ready"):
        return result["client"]
    error = result.get("error")
    if "client" in result:
        detail = f"has no workers after {WORKERS_TIMEOUT_S:g} s"
    elif error is None:
        detail = f"no Dask scheduler answered within {SCHEDULER_TIMEOUT_S:g} s"
    else:
        detail = f"cannot reach it ({' '.join(str(error).split())[:200] or type(error).__name__})"
    raise InputError(f"--scheduler: {address}: {detail}")


class Engine:
    """Where flights run: ``"serial"`` (this process), an embedded LocalCluster (``None``, on
    ``workers`` processes, default all cores) or the Dask scheduler at ``scheduler``.

    Use as a context manager; :meth:`map` yields ``fn(item)`` results as they complete."""

    def __init__(self, scheduler: str | None = None, workers: int | None = None):
        self.scheduler, self.workers = scheduler, workers
        self.client = self.cluster = None
        self.description = "this process"
        self.n_workers = 1
        self.no_workers_s = NO_WORKERS_S
        self.where = "the embedded LocalCluster" if scheduler is None else f"--scheduler {scheduler}"

    def __enter__(self):
        if self.scheduler == "serial":
            return self
        import logging

        from distributed import Client, LocalCluster

        for name in ("distributed", "distributed.worker", "distributed.scheduler", "distributed.nanny"):
            logging.getLogger(name).setLevel(logging.ERROR)
        if self.scheduler is None:
            self.cluster = LocalCluster(n_workers=self.workers or os.cpu_count() or 1,
                                        threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.CRITICAL,
                                        # no dashboard, and its HTTP server (which starts
                                        # anyway) on a free port: no clash with another cluster
                                        scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"})
            self.client = Client(self.cluster)
        else:
            self.client = _connect(self.scheduler)
        self.n_workers = max(1, len(self.client.scheduler_info(n_workers=-1)["workers"])) \
            if self.cluster is None else len(self.cluster.workers)
        self.client.run(_warm_up)  # every worker imports the simulator now, not on its first flight
        self.description = (f"a LocalCluster of {self.n_workers} workers" if self.cluster is not None
                            else f"the Dask scheduler at {self.scheduler} ({self.n_workers} workers)")
        return self

    def __exit__(self, *exc):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def map(self, fn, items, *args, key=None, in_flight: int | None = None):
        """Yield ``fn(item, *args)`` for each item of the iterable ``items``, in the order they
        complete; on a cluster, at most ``in_flight`` tasks (default four a worker) are
        submitted ahead, so that a lazy ``items`` is consumed as the work goes.

        Raises
        ------
        ClusterLost
            When the cluster has had no worker for :attr:`no_workers_s` seconds.
        """
        if self.client is None:
            for item in items:
                yield fn(item, *args)
            return
        from distributed import as_completed

        limit = in_flight or 4 * self.n_workers
        source = iter(items)
        pending = as_completed()
        exhausted = False
        last_check, workerless_since = time.monotonic(), None

        def top_up():
            nonlocal exhausted
            while not exhausted and pending.count() < limit:
                item = next(source, None)
                if item is None:
                    exhausted = True
                    return
                pending.add(self.client.submit(fn, item, *args, pure=False,
                                               key=None if key is None else key(item)))

        top_up()
        while not pending.is_empty():
            ready = pending.next_batch(block=False)
            for future in ready:
                try:
                    result = future.result(timeout=1.0)
                except TimeoutError:  # its result was on a worker that is gone: it runs again
                    pending.add(future)
                    continue
                future.release()
                yield result
            if ready:
                workerless_since = None
                top_up()
                continue
            time.sleep(0.05)
            now = time.monotonic()
            if now - last_check >= 1.0:
                last_check = now
                if self.client.nthreads():
                    workerless_since = None
                elif workerless_since is None:
                    workerless_since = now
                elif now - workerless_since >= self.no_workers_s:
                    raise ClusterLost(f"{self.where}: no workers for {self.no_workers_s:g} s "
                                      f"({pending.count()} task(s) waiting); start workers (or "
                                      "fly on the embedded LocalCluster) and rerun")


def _warm_up() -> None:
    import slflc.experiments.campaign  # noqa: F401
    import slflc.sim.flight  # noqa: F401


@dataclass
class CampaignResult:
    flights: int
    skipped: int
    flown: int
    failed: int
    refused: int
    elapsed_s: float
    engine: str
    rows: object = None  # the whole dataset (DataFrame) after the run
    notes: list = field(default_factory=list)  # what reading the folder found (duplicates, corrupt parts)
    hashes: set = field(default_factory=set)   # the campaign's flights' hashes


def run_campaign(campaign: Campaign, out_dir: str | Path, scheduler: str | None = None,
                 workers: int | None = None, progress: bool = True, flush_rows: int = 64,
                 flush_s: float = 5.0, on_row=None, engine: Engine | None = None) -> CampaignResult:
    """Fly the campaign's flights not yet under DIR and stream their rows into DIR/flights/.

    Parameters
    ----------
    campaign : Campaign
    out_dir : path
        The dataset's folder (made if missing); its rows are kept and their flights skipped.
    scheduler : str, optional
        "serial", None (an embedded LocalCluster) or a Dask scheduler's address.
    workers : int, optional
        The LocalCluster's processes (default: all cores).
    progress : bool
        A progress bar with the ETA.
    flush_rows, flush_s : int, float
        Write a part file every so many rows or seconds.
    on_row : callable, optional
        Called with each row after it is added (and the writer, to flush): for tests.
    engine : Engine, optional
        An engine already entered (its scheduler and workers win).
    """
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise storage_error(exc, out_dir) from None
    with FolderLock(out_dir):
        return _run_locked(campaign, out_dir, scheduler, workers, progress, flush_rows, flush_s,
                           on_row, engine)


def _run_locked(campaign, out_dir, scheduler, workers, progress, flush_rows, flush_s, on_row,
                engine) -> CampaignResult:
    from tqdm import tqdm

    started = time.perf_counter()
    remove_temporaries(out_dir)  # what a killed run left half-written (no writer runs now)
    total = flight_count(campaign)
    before = read_dataset(out_dir, quarantine=True)
    _write_manifest(campaign, out_dir, total)
    run = _Run(campaign, set(before.rows["hash"]), PartWriter(out_dir, flush_rows, flush_s), on_row)
    series = str(out_dir / "series") if campaign.time_series else None
    own = engine is None
    if own and len(set(before.rows["hash"])) >= total:
        scheduler = "serial"  # every flight is already done: no cluster to start for none left
    engine = engine or Engine(scheduler, workers)
    try:
        if own:
            engine.__enter__()
        with tqdm(total=total, desc=f"slflc campaign {campaign.name}", unit="flight",
                  disable=not progress, leave=True) as run.bar:
            size = 1 if engine.client is None else batch_size(total, engine.n_workers)
            for rows in engine.map(fly_batch, _chunks(run.todo(), size), series,
                                   key=lambda t: f"flights-{t[0].hash[:16]}-{len(t)}-{uuid.uuid4().hex[:8]}"):
                if not run.take(rows):
                    break  # a full disk or a read-only folder: stop flying into it
    except (StorageError, ClusterLost) as exc:
        run.problem = run.problem or exc
    finally:
        try:
            run.writer.flush()
        except StorageError as exc:
            run.problem = run.problem or exc
        if own:
            engine.__exit__(None, None, None)
    if run.problem is not None:
        run.raise_problem(total)
    after = read_dataset(out_dir)
    return CampaignResult(flights=total, skipped=total - run.counts["flown"], flown=run.counts["flown"],
                          failed=run.counts["failed"], refused=run.counts["refused"],
                          elapsed_s=time.perf_counter() - started, engine=engine.description,
                          rows=after.rows,
                          notes=before.notes() + (after.notes() if after.duplicates else []),
                          hashes=run.seen)


class _Run:
    """One run of a campaign: the flights still to fly, the rows as they come and what stopped it."""

    def __init__(self, campaign: Campaign, done: set, writer: PartWriter, on_row):
        self.campaign, self.done, self.writer, self.on_row = campaign, done, writer, on_row
        self.counts = {"skipped": 0, "flown": 0, "failed": 0, "refused": 0, "unrecorded": 0}
        self.seen: set[str] = set()
        self.problem: Exception | None = None
        self.bar = None

    def todo(self):
        """The flights still to fly, as the design expands: the bar counts the ones found done
        (and a design's repeats of a flight) from the first second."""
        for f in iter_flights(self.campaign):
            if f.hash in self.done or f.hash in self.seen:
                self.counts["skipped"] += 1
                self.seen.add(f.hash)
                self.bar.update(1)
                continue
            self.seen.add(f.hash)
            self.counts["flown"] += 1
            yield f

    def take(self, rows: list[dict]) -> bool:
        """Write a batch's rows; False once a row could not be stored (the run must stop)."""
        for row in rows:
            self.bar.update(1)
            message = row.pop(NOT_RECORDED, None)
            if message is not None:  # flown, not stored: it flies again next time
                self.counts["unrecorded"] += 1
                self.problem = self.problem or StorageError(*message)
                continue
            self.writer.add(row)
            self.counts["failed"] += row["exit_code"] == 1
            self.counts["refused"] += row["exit_code"] == 2
            if self.on_row is not None:
                self.on_row(row, self.writer)
        return self.problem is None

    def raise_problem(self, total: int) -> None:
        problem, writer = self.problem, self.writer
        lost = len(writer.buffer) + self.counts["unrecorded"]
        then = (f" ({writer.written} flight(s) of this run written and kept; {lost} flown but not "
                f"written, and the {total - self.counts['skipped'] - writer.written - lost} not "
                "flown, fly on the next run)")
        if isinstance(problem, StorageError):
            raise StorageError(problem.path, problem.reason, problem.remedy + then)
        raise type(problem)(f"{problem}{then}")


def _chunks(items, size: int):
    """``items`` (an iterator) as lists of ``size``."""
    chunk = []
    for item in items:
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def _write_manifest(campaign: Campaign, out_dir: Path, flights: int) -> None:
    manifest = {"name": campaign.name, "source": campaign.source, "design": campaign.design,
                "controllers": campaign.controllers,
                "factors": [f.path for f in campaign.factors], "report_axes": campaign.report_axes,
                "flights": flights, "row_version": ROW_VERSION}
    write_text(out_dir / "campaign.json", json.dumps(manifest, indent=2))


def campaign_rows(campaign: Campaign, rows, hashes: set | None = None):
    """The rows of ``rows`` that belong to ``campaign`` (a DIR may hold earlier campaigns');
    ``hashes``, when given, are its flights' (a :class:`CampaignResult`'s), saving an expansion."""
    hashes = hashes if hashes is not None else {f.hash for f in iter_flights(campaign)}
    return rows[rows["hash"].isin(hashes)].reset_index(drop=True)
