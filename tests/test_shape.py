"""The shape the code keeps (issue 21): cohesion instead of a line cap — no function over 80
lines, and no module importing another module's private name (a name used elsewhere is public
and documented). The complexity cap (10) is ruff's C901, in `make lint`."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "linewalk"
MODULES = sorted(SRC.rglob("*.py"))
MAX_FUNCTION_LINES = 80


def _module_name(path: Path, src: Path = SRC) -> str:
    parts = path.relative_to(src.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def long_functions(path: Path, limit: int = MAX_FUNCTION_LINES) -> dict[str, int]:
    """Every function (methods and nested functions too) of ``path`` longer than ``limit``
    lines, decorators and docstring included, by "relative path:qualified name"."""
    found: dict[str, int] = {}
    rel = path.relative_to(SRC).as_posix() if path.is_relative_to(SRC) else path.name

    def visit(node: ast.AST, prefix: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    first = min([child.lineno, *(d.lineno for d in child.decorator_list)])
                    lines = (child.end_lineno or child.lineno) - first + 1
                    if lines > limit:
                        found[f"{rel}:{name}"] = lines
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(ast.parse(path.read_text(encoding="utf-8")), "")
    return found


def test_no_function_over_80_lines() -> None:
    found = {k: v for p in MODULES for k, v in long_functions(p).items()}
    assert found == {}, "split these functions (one concept each)"


def test_the_length_check_sees_one(tmp_path: Path) -> None:
    body = "\n".join(f"        x{i} = {i}" for i in range(85))
    probe = tmp_path / "probe.py"
    probe.write_text(
        f"class A:\n    @staticmethod\n    def long():\n{body}\n    def short():\n        pass\n"
    )
    assert long_functions(probe) == {"probe.py:A.long": 87}


def private_imports(path: Path, src: Path = SRC) -> list[str]:
    """``from linewalk.x import _name`` in ``path`` where ``linewalk.x`` is another module."""
    here = _module_name(path, src) if path.is_relative_to(src.parent) else path.stem
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom) or not (node.module or "").startswith("linewalk"):
            continue
        for alias in node.names:
            private = alias.name.startswith("_") and not alias.name.startswith("__")
            if private and node.module != here:
                found.append(f"{here} imports {node.module}.{alias.name}")
    return found


@pytest.mark.parametrize("folder", ["src", "tests", "benchmarks", "examples"])
def test_no_import_of_another_modules_private_names(folder: str) -> None:
    root = SRC.parents[1] / folder
    found = [f for path in sorted(root.rglob("*.py")) for f in private_imports(path)]
    assert found == []


def test_the_private_import_check_sees_one(tmp_path: Path) -> None:
    """The check is not vacuous: a module importing another module's private name is caught,
    even within its own package; its own private names are its business."""
    src = tmp_path / "linewalk"
    (src / "control").mkdir(parents=True)
    probe = src / "control" / "probe.py"
    probe.write_text(
        "from linewalk.control.braking import _private\nfrom linewalk.control.probe import _own\n",
        encoding="utf-8",
    )
    assert private_imports(probe, src) == [
        "linewalk.control.probe imports linewalk.control.braking._private"
    ]
