"""The map in docs/architecture.md holds (issue 21): no import cycle between modules and no import
that climbs a layer or crosses to a peer, counting every import (module level, inside functions,
under ``TYPE_CHECKING``), read from the ``ast`` of every module in ``src/linewalk``."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "linewalk"
DOC = ROOT / "docs" / "architecture.md"
# imports the doc forbids beyond the layers: (importer unit, imported unit)
FORBIDDEN = {("edge.runtime", "running.sim")}


def module_name(path: Path, src: Path = SRC) -> str:
    parts = path.relative_to(src.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_lines(doc: Path = DOC) -> list[list[str]]:
    """The ``layers`` block of the doc, top line first, each line a list of units."""
    text = doc.read_text(encoding="utf-8")
    start = text.index("```layers\n") + len("```layers\n")
    block = text[start : text.index("```", start)]
    return [
        line.split() for line in block.splitlines() if line.strip() and not line.startswith("#")
    ]


@dataclass(frozen=True)
class Layers:
    """Each unit's rank (0 at the bottom); peers share a rank."""

    rank: dict[str, int]

    @classmethod
    def from_lines(cls, lines: list[list[str]]) -> Layers:
        return cls({unit: len(lines) - 1 - i for i, line in enumerate(lines) for unit in line})

    def unit(self, module: str) -> str | None:
        """The longest unit that is ``module`` or a package holding it (``linewalk`` itself: the
        package's root modules, ``__init__`` and ``__main__``)."""
        if module in ("linewalk", "linewalk.__main__"):
            return "linewalk" if "linewalk" in self.rank else None
        names = module.removeprefix("linewalk.")
        best = None
        for unit in self.rank:
            if names == unit or names.startswith(unit + "."):
                best = unit if best is None or len(unit) > len(best) else best
        return best


def _imports(path: Path, modules: set[str], src: Path) -> set[str]:
    """Every linewalk module that ``path`` imports, wherever the import statement stands."""
    here = module_name(path, src)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    found: set[str | None] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {resolve(a.name) for a in node.names if a.name.split(".")[0] == "linewalk"}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join(parts + ([base] if base else []))
            if base.split(".")[0] != "linewalk":
                continue
            for alias in node.names:
                full = f"{base}.{alias.name}"
                found.add(full if full in modules else resolve(base))
    found.discard(None)
    found.discard(here)
    return {name for name in found if name is not None}


def import_graph(src: Path = SRC) -> dict[str, set[str]]:
    paths = {module_name(p, src): p for p in src.rglob("*.py")}
    return {name: _imports(path, set(paths), src) for name, path in paths.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, ())))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def layer_violations(graph: dict[str, set[str]], layers: Layers) -> list[str]:
    """Imports that climb a layer, cross to a peer, start or end outside every unit, or are
    forbidden by the doc."""
    found = []
    for importer, imported in sorted((a, b) for a, targets in graph.items() for b in targets):
        here, there = layers.unit(importer), layers.unit(imported)
        if here is None or there is None:
            found.append(f"{importer} -> {imported}: a module outside every unit of the doc")
        elif (here, there) in FORBIDDEN:
            found.append(f"{importer} -> {imported}: {here} may not import {there}")
        elif here != there and layers.rank[there] >= layers.rank[here]:
            kind = "a peer" if layers.rank[there] == layers.rank[here] else "a layer above"
            found.append(f"{importer} -> {imported}: {here} imports {kind} ({there})")
    return found


def test_no_import_cycle() -> None:
    assert cycles(import_graph()) == []


def test_no_import_climbs_a_layer() -> None:
    assert layer_violations(import_graph(), Layers.from_lines(layer_lines())) == []


def test_every_package_is_in_the_map() -> None:
    """Every package under src/linewalk sits in a unit of the doc (a new folder is drawn on the map)."""
    layers = Layers.from_lines(layer_lines())
    packages = {module_name(p.parent / "__init__.py") for p in SRC.rglob("__init__.py")}
    containers = {"linewalk.core", "linewalk.control", "linewalk.running", "linewalk.edge"}
    assert sorted(p for p in packages - containers if layers.unit(p) is None) == []


def _write(src: Path, files: dict[str, str]) -> None:
    for name, body in files.items():
        path = src / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(body, encoding="utf-8")


def test_the_checks_see_a_cycle_and_a_climb(tmp_path: Path) -> None:
    """The checks are not vacuous: a cycle hidden in a function and under TYPE_CHECKING, an import
    of a layer above, one of a peer and a relative one are all caught."""
    src = tmp_path / "linewalk"
    _write(
        src,
        {
            "__init__.py": "",
            "core/__init__.py": "",
            "core/units.py": "def f():\n    from linewalk.core import models\n",
            "core/models/__init__.py": "from typing import TYPE_CHECKING\n"
            "if TYPE_CHECKING:\n    from linewalk.core.units import f\n",
            "control/__init__.py": "",
            "control/braking.py": "from ..core.models import thing\n",
            "control/servo_split.py": "import linewalk.control.braking\n",
        },
    )
    layers = Layers.from_lines(
        [["control.braking", "control.servo_split"], ["core.models"], ["core.units"]]
    )
    graph = import_graph(src)
    assert cycles(graph) == [["linewalk.core.models", "linewalk.core.units"]]
    assert graph["linewalk.control.braking"] == {"linewalk.core.models"}
    found = layer_violations(graph, layers)
    assert any("core.units imports a layer above (core.models)" in f for f in found)
    assert any("control.servo_split imports a peer (control.braking)" in f for f in found)
    assert not any(f.startswith("linewalk.control.braking") for f in found)


@pytest.mark.parametrize("unit", sorted(Layers.from_lines(layer_lines()).rank))
def test_every_unit_of_the_map_exists(unit: str) -> None:
    """The doc draws no unit the tree does not have."""
    path = SRC.parent / "linewalk" / Path(*unit.split(".")) if unit != "linewalk" else SRC
    assert path.is_dir() or path.with_suffix(".py").is_file(), unit


def test_the_readme_layout_lists_every_package() -> None:
    """The README's "How it is built" block names every package of the tree."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    start = readme.index("## How it is built")
    block = readme[start : readme.index("\n## ", start + 1)]
    packages = sorted(
        p.parent.relative_to(SRC).as_posix() for p in SRC.rglob("__init__.py") if p.parent != SRC
    )
    missing = []
    for package in packages:
        parts = package.split("/")
        name = "/".join(parts[-2:]) if len(parts) > 2 else parts[-1]
        if f"{name}/" not in block:
            missing.append(package)
    assert missing == []
