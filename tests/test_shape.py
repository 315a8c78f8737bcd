"""The shape the code keeps (issue 11): no module in src/ over 400 lines, and no import of another
package's private names (a leading underscore is a package's own business)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "linewalk"
MODULES = sorted(SRC.rglob("*.py"))
MAX_LINES = 400


def _module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _package(module: str, is_package: bool) -> str:
    return module if is_package else module.rpartition(".")[0]


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(SRC)))
def test_no_module_over_400_lines(path: Path) -> None:
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(SRC)}: {lines} lines"


def _private_imports(path: Path) -> list[str]:
    here = _package(_module_name(path), path.name == "__init__.py")
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if not isinstance(node, ast.ImportFrom) or not (node.module or "").startswith("linewalk"):
            continue
        source = node.module or ""
        source_is_package = (SRC.parent / source.replace(".", "/") / "__init__.py").exists()
        there = _package(source, source_is_package)
        for alias in node.names:
            if alias.name.startswith("_") and not alias.name.startswith("__") and there != here:
                found.append(f"{_module_name(path)} imports {source}.{alias.name}")
    return found


def test_no_import_of_another_packages_private_names() -> None:
    found = [f for path in MODULES for f in _private_imports(path)]
    assert found == []


def test_the_private_import_check_sees_one(tmp_path: Path) -> None:
    """The check is not vacuous: a module of linewalk.running.sim importing a private name of
    linewalk.control is caught, one of linewalk.control importing its own package's is not."""
    probe = SRC / "running" / "sim" / "_shape_probe.py"
    own = SRC / "control" / "_shape_probe_own.py"
    try:
        probe.write_text("from linewalk.control.braking import _private\n", encoding="utf-8")
        own.write_text("from linewalk.control.braking import _private\n", encoding="utf-8")
        assert _private_imports(probe) == [
            "linewalk.running.sim._shape_probe imports linewalk.control.braking._private"
        ]
        assert _private_imports(own) == []
    finally:
        probe.unlink(missing_ok=True)
        own.unlink(missing_ok=True)
