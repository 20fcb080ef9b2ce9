"""Units a reader can hold in their head: no function over 60 lines and no class over 300 in the
package (the count includes the docstring), and no function over 60 lines in the bindings."""

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "python" / "slflc"
BINDINGS = ROOT / "cpp" / "python"
FUNCTION_MAX, CLASS_MAX = 60, 300


def too_long(source: str, name: str) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(source)):
        length = getattr(node, "end_lineno", 0) - getattr(node, "lineno", 0) + 1
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and length > FUNCTION_MAX:
            out.append(f"{name}:{node.lineno} {node.name}() {length} lines")
        elif isinstance(node, ast.ClassDef) and length > CLASS_MAX:
            out.append(f"{name}:{node.lineno} class {node.name} {length} lines")
    return out


def long_cpp_functions(source: str, name: str) -> list[str]:
    """Top-level C++ functions (and NB_MODULE) whose body spans more than FUNCTION_MAX lines:
    a line that opens a definition at column 0 to the line of its closing brace at column 0."""
    out, start, head = [], None, ""
    for i, line in enumerate(source.splitlines(), 1):
        if start is None and re.match(r"^[A-Za-z_].*\)\s*(const\s*)?(noexcept\s*)?\{\s*$", line):
            start, head = i, line.strip()
        elif start is not None and line.startswith("}"):
            if i - start + 1 > FUNCTION_MAX:
                out.append(f"{name}:{start} {head[:60]} {i - start + 1} lines")
            start = None
    return out


def test_the_checkers_find_a_long_unit():
    body = "\n".join(f"    x{i} = {i}" for i in range(FUNCTION_MAX))
    assert too_long(f"def f():\n{body}\n", "m.py") == ["m.py:1 f() 61 lines"]
    assert too_long("def f():\n    pass\n", "m.py") == []
    cpp = "void f(int a) {\n" + "    ++a;\n" * FUNCTION_MAX + "}\n"
    assert long_cpp_functions(cpp, "b.cpp") == ["b.cpp:1 void f(int a) { 62 lines"]


def test_no_long_function_or_class_in_the_package():
    found = [hit for path in sorted(PACKAGE.rglob("*.py"))
             for hit in too_long(path.read_text(), str(path.relative_to(ROOT)))]
    assert not found, "\n".join(found)


def test_no_long_function_in_the_bindings():
    found = [hit for path in sorted(BINDINGS.glob("*.cpp"))
             for hit in long_cpp_functions(path.read_text(), str(path.relative_to(ROOT)))]
    assert not found, "\n".join(found)
