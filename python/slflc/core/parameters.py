"""The simulator's parameters as the C++ core declares them, once.

Each parameter struct of ``cpp/sim`` is declared by one list (``SLFLC_*_PARAMETERS``): name,
range, unit, description and default. The core's range checks and its bindings come from that
list, and so does everything here: the scenario schema's fields (:func:`schema_fields`) and the
copy of a validated scenario section onto the core's struct (:func:`copy_declared`).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Optional

from pydantic import Field

from slflc import _core

#: {struct name: {"section": scenario section, "parameters": [declaration, ...]}}
TABLES: dict[str, dict] = _core.parameter_tables()


def declarations(struct: str) -> list[dict]:
    """The declarations of ``struct``'s parameters (name, kind, lo, hi, unit, default, ...)."""
    return TABLES[struct]["parameters"]


def _number(p: dict):
    bounds = {("gt" if p["lo_open"] else "ge"): p["lo"], ("lt" if p["hi_open"] else "le"): p["hi"]}
    return Annotated[float, Field(allow_inf_nan=False, strict=True, **bounds)]


def _description(p: dict) -> str:
    return f"{p['description']} ({p['unit']})" if p["unit"] else p["description"]


def schema_field(p: dict) -> tuple[Any, Any]:
    """A pydantic ``(type, FieldInfo)`` pair for one declaration."""
    if p["kind"] == "flag":  # strict: TOML's true/false only, not "yes" or 1
        kind: Any = Annotated[bool, Field(strict=True)]
    elif p["kind"] == "integer":
        kind = Annotated[int, Field(strict=True, ge=int(p["lo"]), le=int(p["hi"]))]
    elif p["kind"] == "vector":
        number = _number(p)
        kind = tuple[number, number, number]
    else:
        kind = _number(p)
    if p["optional"]:  # unset (None here, NaN in the core) is allowed and the default
        kind = Optional[kind]
    default = ... if p["required"] else p["default"]
    return kind, Field(default, description=_description(p))


def schema_fields(*structs: str) -> dict[str, tuple[Any, Any]]:
    """The pydantic fields of every parameter of ``structs``, for ``pydantic.create_model``."""
    return {p["name"]: schema_field(p) for s in structs for p in declarations(s)}


def copy_declared(target, source, *structs: str):
    """Set every declared parameter of ``structs`` on the core struct ``target`` from ``source``
    (a scenario section holding the same keys); returns ``target``."""
    for s in structs:
        for p in declarations(s):
            value = getattr(source, p["name"])
            if value is None:  # unset
                value = (math.nan,) * 3 if p["kind"] == "vector" else math.nan
            setattr(target, p["name"], value)
    return target


def parameter_table_markdown() -> str:
    """The declared parameters as Markdown tables, one per scenario section."""
    lines: list[str] = []
    for struct, table in TABLES.items():
        section = table["section"] or "(top level)"
        lines += [f"### `[{section}]` ({struct})", "", "| key | default | range | unit | meaning |",
                  "| --- | --- | --- | --- | --- |"]
        if struct == "TricopterParams":
            lines.append(f"| `airframe` | tricopter | {', '.join(_core.airframes)} |  | the vehicle's "
                         "geometry; its preset (below) fills the keys the table leaves out |")
        for p in table["parameters"]:
            if p["kind"] == "flag":
                allowed = "true / false"
            else:
                allowed = f"{'(' if p['lo_open'] else '['}{p['lo']:g}, {p['hi']:g}{')' if p['hi_open'] else ']'}"
            default = "required" if p["required"] else "unset" if p["default"] is None else p["default"]
            if isinstance(default, tuple):
                default = ", ".join(f"{v:g}" for v in default)
            lines.append(f"| `{p['name']}` | {default} | {allowed} | {p['unit']} | {p['description']} |")
        lines.append("")
        if struct == "TricopterParams":
            lines += _airframe_presets()
    return "\n".join(lines)


def _airframe_presets() -> list[str]:
    """The [vehicle] keys in which each airframe's preset differs from Table 1's tricopter."""
    names = list(_core.airframes)
    presets = {a: _core.airframe_preset(getattr(_core.Airframe, a)) for a in names}
    lines = ["Airframe presets (`[vehicle] airframe = ...`, or `--airframe`), where they differ "
             "from the tricopter's; sources in `cpp/sim/include/slflc/sim/tricopter.hpp`:", "",
             "| key | " + " | ".join(f"{a} ({_core.airframes[a]['label']}, MAV_TYPE "
                                     f"{_core.airframes[a]['mav_type']})" for a in names) + " |",
             "| --- |" + " --- |" * len(names)]
    for p in declarations("TricopterParams"):
        values = []
        for a in names:
            v = getattr(presets[a], p["name"])
            values.append(", ".join(f"{c:.4g}" for c in v) if p["kind"] == "vector" else f"{v:.4g}")
        if len(set(values)) > 1:
            lines.append(f"| `{p['name']}` | " + " | ".join(values) + " |")
    return lines + [""]


if __name__ == "__main__":  # python -m slflc.core.parameters > docs/parameters.md
    print("# Scenario parameters\n")
    print("Generated from the core's declarations by `python -m slflc.core.parameters`; do not edit.\n")
    print(parameter_table_markdown(), end="")
