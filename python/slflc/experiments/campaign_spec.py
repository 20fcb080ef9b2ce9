"""A campaign file: its factors, its design, and the flights it expands into, each with its hash.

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
records) identifies it, so that a rerun skips the flights already in DIR
(:mod:`slflc.experiments.campaign_store`).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from slflc.core.errors import InputError
from slflc.scenario.schema import LAWS, ScenarioError
from slflc.scenario.files import load_scenario, packaged_scenario, parse_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

DESIGNS = ("grid", "random", "lhs", "zip")
#: how the metrics are computed: part of every flight's hash (bump it when a metric changes)
ROW_VERSION = 1
STEADY_STATE_WINDOW_S = 8.0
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


def _set_value(target: dict, key: str, index: int | None, value, where: str) -> None:
    """``target[key]`` (its entry ``index``) set to ``value``: a list replaced by a copy, one
    number given for a per-axis list set on every axis."""
    current = target[key]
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


def set_path(data: dict, path: str, value) -> None:
    """Set the scenario key ``path`` (dotted, with optional ``[i]``) in ``data``, a scenario as
    :meth:`Scenario.model_dump` gives it (every key present), in place. The tables and lists on
    the path are replaced by copies before they change: what ``data`` shares with another
    scenario (a shallow copy's tables) is left as it was.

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
                _set_value(target, key, index, value, where)
                continue
            if isinstance(current, list) and (not current or isinstance(current[0], dict)):
                if index is not None:
                    if index >= len(current):
                        raise InputError(f"{where}: index out of range ({len(current)} entries)")
                    target[key] = current = list(current)
                    current[index] = dict(current[index])
                    next_targets.append(current[index])
                elif not current:
                    raise InputError(f"{where}: the base scenario has none to set")
                else:
                    target[key] = current = [dict(table) for table in current]
                    next_targets.extend(current)
            elif index is not None and isinstance(current, (list, tuple)):
                raise InputError(f"{where}: a number, with no key under it")
            elif index is not None:
                raise InputError(f"{where}: not a list")
            elif isinstance(current, dict):
                target[key] = current = dict(current)
                next_targets.append(current)
            else:
                what = ("a list of numbers" if isinstance(current, (list, tuple)) else
                        "a number" if isinstance(current, (int, float)) else "a value")
                raise InputError(f"{where}: {what}, with no key under it")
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
    packaged = packaged_scenario(value)
    if packaged is not None:
        return packaged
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
    for i, f in enumerate(factors):
        for g in factors[:i]:
            if _overlap(g.path, f.path):
                raise _err(source, f"factors.{f.path}", f"sets what factors.{g.path} sets too "
                           "(a row would name one value and the flight fly the other): keep one")
    for f in factors:
        probes = f.values if f.values is not None else [f._cast(f.low), f._cast(f.high)]
        for value in probes:
            trial = dict(base)
            try:
                set_path(trial, f.path, value)
            except InputError as exc:
                raise InputError(f"{source}: factors.{exc}") from None
            try:
                parse_scenario(trial, "", law_checks=False)
            except ScenarioError as exc:
                raise InputError(f"{source}: factors.{f.path}: {str(exc).split(': ', 1)[1]}") from None
    return factors


def _overlap(a: str, b: str) -> bool:
    """Whether scenario keys ``a`` and ``b`` set some value in common: one's segments begin the
    other's, each index the same or absent (fans.speed and fans[0].speed; rates and rates[1])."""
    sa, sb = _segments(a), _segments(b)
    return all(ka == kb and (ia is None or ib is None or ia == ib)
               for (ka, ia), (kb, ib) in zip(sa, sb))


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
        data = dict(campaign.base)  # set_path copies what it changes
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
