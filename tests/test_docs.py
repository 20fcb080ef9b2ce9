"""The documents match the code: every module docs/architecture.md names exists and every
module of the package is named there, every layer is in it, the README stays short and keeps its
two commands, and the documents it sends a reader to exist."""

from __future__ import annotations

import re
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "slflc"
ARCHITECTURE = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
README = (ROOT / "README.md").read_text(encoding="utf-8")


def source(dotted: str) -> Path | None:
    path = PACKAGE.parent.joinpath(*dotted.split("."))
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def exists(dotted: str) -> bool:
    """A module of the package, or a name its module defines (``slflc.sim.flight.simulate``,
    ``slflc.PositionController.from_scenario``); anything of the extension ``slflc._core``."""
    parts = dotted.split(".")
    if parts[:2] == ["slflc", "_core"]:
        return True
    for i in range(len(parts), 0, -1):
        found = source(".".join(parts[:i]))
        if found is not None:
            return i == len(parts) or re.search(
                rf"^\s*(def |class )?{parts[i]}\b|[\"']{parts[i]}[\"']", found.read_text(), re.M) is not None
    return False


def named_in(text: str) -> set[str]:
    """The dotted names of the package that ``text`` names: written out, or short after a module
    in a table cell (`slflc.report.plots`, `flight_report`, ...)."""
    named = set(re.findall(r"(?<![/\w])slflc(?:\.[A-Za-z_]\w*)+(?!\.hpp)", text))
    named = {n for n in named if not n.endswith(".hpp")}
    for row in re.findall(r"`(slflc(?:\.\w+)+)\.\w+`((?:, `\w+`)+)", text):
        named |= {f"{row[0]}.{name}" for name in re.findall(r"`(\w+)`", row[1])}
    return named


def package_modules() -> list[str]:
    """Every module of the package (a subpackage's ``__init__`` is its layer, not a module)."""
    return sorted(".".join(p.relative_to(PACKAGE.parent).with_suffix("").parts)
                  for p in PACKAGE.rglob("*.py") if p.name != "__init__.py")


def unnamed(text: str, modules: list[str]) -> list[str]:
    named = named_in(text)
    return [m for m in modules if m not in named]


def test_every_module_of_the_package_is_named_in_the_architecture():
    modules = package_modules()
    assert "slflc.experiments.campaign_store" in modules and "slflc.vehicle.logs.ulog" in modules
    assert unnamed(ARCHITECTURE, modules) == []


def test_the_converse_check_finds_a_module_left_out():
    row = "| experiments | `slflc.experiments.tune`, `onset` | tuning |\n"
    modules = ["slflc.experiments.tune", "slflc.experiments.onset", "slflc.experiments.campaign_store"]
    assert unnamed(row, modules) == ["slflc.experiments.campaign_store"]
    assert unnamed(row.replace(", `onset`", ""), modules) == ["slflc.experiments.onset",
                                                             "slflc.experiments.campaign_store"]
    # three levels deep, and a name that merely starts like a module's is not the module
    assert unnamed("`slflc.vehicle.logs.ulog`, `dataflash`; slflc.vehicle.logs.segmentsx",
                   ["slflc.vehicle.logs.dataflash", "slflc.vehicle.logs.segments"]) == [
        "slflc.vehicle.logs.segments"]


def test_every_module_the_architecture_names_exists():
    named = named_in(ARCHITECTURE)
    folders = set(re.findall(r"\b(?:python/slflc/)?(\w+)/(\w+)\.py\b", ARCHITECTURE))
    missing = sorted(n for n in named if not exists(n))
    missing += sorted(f"{a}/{b}.py" for a, b in folders
                      if not any((base / a / f"{b}.py").is_file() for base in (PACKAGE, PACKAGE.parent, ROOT)))
    assert named and not missing, missing


def test_every_layer_is_in_the_architecture_and_a_package():
    order = tomllib.loads((ROOT / "docs" / "layers.toml").read_text())["order"]
    for layer in order:
        assert f"slflc.{layer}" in ARCHITECTURE or f"\n  {layer} " in ARCHITECTURE, layer
        assert (PACKAGE / layer / "__init__.py").is_file(), layer


def test_the_readme_is_short_and_keeps_its_two_commands():
    assert len(README.splitlines()) <= 200
    assert "pip install . && slflc reproduce --out results\nbash scripts/test-all\n" in README


def test_the_documents_the_readme_names_exist():
    named = set(re.findall(r"`(docs/[\w./-]+)`", README))
    assert {"docs/architecture.md", "docs/vehicle.md", "docs/results.md", "docs/adding-a-law.md"} <= named
    assert [n for n in named if not (ROOT / n).exists()] == []
