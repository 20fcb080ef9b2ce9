"""The package's imports flow one way, down the layers declared in docs/layers.toml, with no cycle
between modules and no import of slflc hidden inside a function."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "slflc"
ORDER = tomllib.loads((ROOT / "docs" / "layers.toml").read_text())["order"]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(path: Path):
    """(imported module, line, inside a function) for every import of slflc in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    package = module_name(path) if path.name == "__init__.py" else module_name(path).rpartition(".")[0]
    functions = [n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]
    local = {id(n) for f in functions for n in ast.walk(f) if n is not f}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[:len(package.split(".")) - node.level + 1] + ([base] if base else []))
            # `from slflc.sim import flight` imports the module slflc.sim.flight
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for target in targets:
            if target == "slflc" or target.startswith("slflc."):
                yield target, node.lineno, id(node) in local


def layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 or (len(parts) == 2 and parts[1] in ORDER) else None


def edges():
    """(importer, imported, where, hidden) for every import between the package's modules; hidden:
    inside a function, of a module that the importer does not import at its top level."""
    for name, path in MODULES.items():
        found = [(t, line, inside) for t, line, inside in imports(path) if t in MODULES]
        top = {t for t, _, inside in found if not inside}
        for target, line, inside in found:
            yield name, target, f"{path.relative_to(ROOT)}:{line}", inside and target not in top | {name}


def against_the_layers(edges):
    """The edges among ``edges`` whose import points up the layers."""
    return [(a, b, where) for a, b, where, _ in edges
            if layer(a) and layer(b) and ORDER.index(layer(b)) < ORDER.index(layer(a))]


def test_every_subpackage_is_a_declared_layer():
    packages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert packages == set(ORDER), "docs/layers.toml and python/slflc/ disagree"


def test_every_import_points_down_the_layers():
    against = [f"{where}: {a} imports {b}" for a, b, where in against_the_layers(edges())]
    assert not against, "imports against the layers:\n" + "\n".join(against)


#: the command line imports a command's modules when the command runs, so that `slflc --help`
#: and each command start without loading every layer (0.6 s against 1.3-1.8 s, measured)
LAZY_LAYERS = ("cli",)


def test_no_module_imports_slflc_inside_a_function():
    hidden = [f"{where}: {a} imports {b}" for a, b, where, inside in edges()
              if inside and layer(a) not in LAZY_LAYERS]
    assert not hidden, "imports of slflc inside functions (they hide cycles):\n" + "\n".join(hidden)


def test_the_modules_import_each_other_without_a_cycle():
    graph: dict[str, set[str]] = {}
    for a, b, _, _ in edges():
        # a package's __init__ gathering its modules' names is no cycle with them
        if a != b and not b.startswith(a + "."):
            graph.setdefault(a, set()).add(b)
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_the_checker_reports_an_import_up_the_layers_and_not_one_down():
    """The direction test can fail: the core importing the CLI is reported, the reverse is not."""
    up = ("slflc.core.laws", "slflc.cli.vehicle", "python/slflc/core/laws.py:1", False)
    down = ("slflc.cli.vehicle", "slflc.core.laws", "python/slflc.cli.vehicle.py:1", False)
    assert against_the_layers([up, down]) == [up[:3]]


def test_the_top_level_modules_stand_outside_the_layers():
    assert layer("slflc") is None and layer("slflc._core") is None
    assert layer("slflc.sim") == "sim" and layer("slflc.sim.flight") == "sim"
