"""The one reader and writer of scenario files (TOML): a file or its tables validated against the
schema and the core's checks, in one line naming the field when they fail; a scenario's tables
written back as TOML."""

from __future__ import annotations

import math
import sys
from importlib import resources
from pathlib import Path

from pydantic import ValidationError

from slflc.scenario.checks import check_scenario
from slflc.scenario.schema import Scenario, ScenarioError, vehicle_with_airframe

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def with_airframe(scenario, airframe: str, source: str = "scenario"):
    """``scenario`` flown by ``airframe`` (:func:`vehicle_with_airframe`), validated again."""
    data = scenario.model_dump()
    data["vehicle"] = vehicle_with_airframe(scenario.vehicle, airframe)
    return parse_scenario(data, source)


def _printable(text: str) -> str:
    """``text`` on one line: control characters (a newline in a key, say) as escapes."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _one_line(exc: ValidationError) -> str:
    err = exc.errors()[0]
    # a check of the whole scenario names its key in the error's context
    location = ".".join(str(p) for p in err["loc"]) or (err.get("ctx") or {}).get("key", "scenario")
    message = err["msg"]
    if err["type"] == "extra_forbidden":
        message = "unknown key"
    elif "input" in err and isinstance(err["input"], (int, float, str, bool)) and not isinstance(err["input"], dict):
        message += f" (got {_printable(repr(err['input']))[:40]})"
    allowed = err.get("ctx") or {}
    hint = ""
    if "expected" in allowed and str(allowed["expected"]) not in message:  # pydantic may say it already
        hint = f" (allowed: {allowed['expected']})"
    extra = f" ({len(exc.errors()) - 1} more)" if len(exc.errors()) > 1 else ""
    return f"{location}: {message}{hint}{extra}"


def _error(message: str) -> ScenarioError:
    return ScenarioError(_printable(message))


def parse_scenario(data: dict, source: str = "scenario", sampled_check: bool = True,
                   law_checks: bool = True) -> Scenario:
    """Validate ``data`` (a scenario's TOML tables): against the schema, then against the core's
    own checks of what relates one field to another, so that what loads also flies.

    Parameters
    ----------
    data : dict
        The scenario's tables, as TOML gives them.
    source : str
        What to name in error messages (the file).
    sampled_check : bool
        Also refuse an SL-FLC whose sampled loop is unstable (:func:`slflc.scenario.stability.sampled_refusal`)
        unless the scenario sets ``controller.allow_unstable``.
    law_checks : bool
        Check the scenario as each of its controllers flies it (False: the schema alone, for
        analysing what would not fly).

    Raises
    ------
    ScenarioError
        One line naming the scenario key.
    """
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise _error(f"{source}: {_one_line(exc)}") from None
    except RecursionError:
        raise _error(f"{source}: scenario: nested too deeply") from None
    reason = check_scenario(scenario, sampled_check) if law_checks else None
    if reason is not None:
        raise _error(f"{source}: {reason}")
    return scenario


#: where the package's own scenario files are
PACKAGED_SCENARIOS = resources.files("slflc") / "scenarios"


def packaged_scenario(name: str) -> Path | None:
    """The scenario file shipped in the package under the bare file name ``name`` (such as
    ``case_III_wind.toml``), or None."""
    if not name or Path(name).name != name:
        return None
    packaged = PACKAGED_SCENARIOS / name
    if not packaged.is_file():
        return None
    with resources.as_file(packaged) as file:
        return Path(file)


def load_scenario(path: str | Path, sampled_check: bool = True, law_checks: bool = True) -> Scenario:
    """The scenario of the TOML file ``path`` (see :func:`parse_scenario`); a bare file name that
    is no file here names a packaged scenario (:func:`packaged_scenario`)."""
    path = Path(path)
    if not path.exists():
        path = packaged_scenario(str(path)) or path
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        shipped = sorted(f.name for f in PACKAGED_SCENARIOS.iterdir()
                         if f.name.endswith(".toml"))
        also = f"; the packaged scenarios: {', '.join(shipped)}" if not path.exists() else ""
        raise _error(f"{path}: cannot read ({exc.strerror}{also})") from None
    except UnicodeDecodeError as exc:
        raise _error(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _error(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise _error(f"{path}: not valid TOML (nested too deeply)") from None
    return parse_scenario(data, str(path), sampled_check, law_checks)


def toml_value(v) -> str:
    """A value as TOML writes it (a string escaped, a list of values as an array)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            raise ValueError(f"not representable in TOML: {v!r}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    raise ValueError(f"not representable in TOML: {v!r}")


def scenario_toml(data: dict, header: str = "") -> str:
    """A scenario's tables (as ``model_dump`` gives them) as TOML that :func:`load_scenario`
    reads back; unset (None) keys are left out."""
    lines = [f"# {line}" for line in header.splitlines()]

    def table(path: str, d: dict) -> None:
        scalars = {k: v for k, v in d.items() if v is not None and not isinstance(v, dict)
                   and not (isinstance(v, list) and v and all(isinstance(x, dict) for x in v))}
        if path and scalars:
            lines.append(f"\n[{path}]")
        lines.extend(f"{k} = {toml_value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(f"{path}.{k}" if path else k, v)
            elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
                for item in v:
                    lines.append(f"\n[[{path}.{k}]]" if path else f"\n[[{k}]]")
                    lines.extend(f"{ik} = {toml_value(iv)}" for ik, iv in item.items() if iv is not None)

    table("", data)
    return "\n".join(lines) + "\n"
