"""The kernel's source, generated from the models' own functions ("every equation once").

The models write each equation once, over a math namespace (:mod:`linewalk.core.models.ops`), for
floats, arrays and CasADi symbols. numba compiles none of those namespaces, so this module
takes the source of each function the kernel calls — the models' functions as they are and the
kernel's own loop — and writes one module of plain float code with the namespace bound to
:mod:`math`:

- ``ops = namespace(...)`` goes; ``ops.exp``/``sqrt``/… become ``math.exp``/…, ``ops.fmax`` and
  ``ops.fmin`` the builtins ``max`` and ``min``, ``ops.where(c, a, b)`` ``(a if c else b)``;
  ``ops is FLOAT`` is true (the float branch is the one taken);
- a frozen dataclass of the models (``ThermalNetwork``, ``ChopperWaveform``, ``ThermalStep``)
  becomes a namedtuple with the same fields, so ``net.winding_capacity_j_per_k`` reads the
  same;
- module constants are written as their values; annotations and decorators are dropped.

Nothing is rewritten by hand: the text of each equation is the models' text. The module is
written under numba's cache directory with the hash of its source in its name, and every
function compiled with ``cache=True``: a change to a model makes a new module, and the
compiled machine code of an unchanged one is reused across processes.
"""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import importlib.util
import inspect
import os
import sys
import tempfile
import textwrap
import types
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["CompiledModule", "compile_functions", "float_source"]

#: the namespace's functions on floats (the FLOAT namespace of core/models/ops.py, as numba reads it)
_OPS = {
    "exp": "math.exp",
    "expm1": "math.expm1",
    "sqrt": "math.sqrt",
    "fabs": "abs",
    "sin": "math.sin",
    "cos": "math.cos",
    "fmax": "max",
    "fmin": "min",
}
_NAMESPACE_NAMES = frozenset({"namespace", "FLOAT", "NUMPY", "CASADI"})


class _FloatNamespace(ast.NodeTransformer):
    """The rewriting of the module docstring's list on one function's tree."""

    def __init__(self) -> None:
        self.ops_names: set[str] = set()

    def visit_Assign(self, node: ast.Assign) -> Any:
        value = node.value
        if (
            isinstance(value, ast.Call)
            and isinstance(value.func, ast.Name)
            and value.func.id == "namespace"
            and len(node.targets) == 1
            and isinstance(node.targets[0], ast.Name)
        ):
            self.ops_names.add(node.targets[0].id)
            return None
        return self.generic_visit(node)

    def visit_Compare(self, node: ast.Compare) -> Any:
        if (
            isinstance(node.left, ast.Name)
            and node.left.id in self.ops_names
            and len(node.ops) == 1
            and isinstance(node.comparators[0], ast.Name)
        ):
            same = node.comparators[0].id == "FLOAT"
            taken = same if isinstance(node.ops[0], ast.Is) else not same
            return ast.copy_location(ast.Constant(taken), node)
        return self.generic_visit(node)

    def visit_Call(self, node: ast.Call) -> Any:
        self.generic_visit(node)
        f = node.func
        if (
            isinstance(f, ast.Attribute)
            and isinstance(f.value, ast.Name)
            and f.value.id in self.ops_names
        ):
            if f.attr == "where":
                c, a, b = node.args
                return ast.copy_location(ast.IfExp(c, a, b), node)
            node.func = ast.copy_location(ast.parse(_OPS[f.attr], mode="eval").body, f)
        return node

    def visit_FunctionDef(self, node: ast.FunctionDef) -> Any:
        node.decorator_list = []
        node.returns = None
        for a in (*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs):
            a.annotation = None
        self.generic_visit(node)
        return node

    def visit_AnnAssign(self, node: ast.AnnAssign) -> Any:
        if node.value is None:
            return None
        return ast.copy_location(ast.Assign([node.target], node.value), node)


def float_source(fn: Callable[..., Any], name: str | None = None) -> str:
    """The source of ``fn`` with its namespace bound to floats (see the module docstring)."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    tree = _FloatNamespace().visit(tree)
    func = tree.body[0]
    if name is not None and isinstance(func, ast.FunctionDef):
        func.name = name
    ast.fix_missing_locations(tree)
    return ast.unparse(tree)


def _free_globals(fn: Callable[..., Any]) -> set[str]:
    """The global names a function's code (and its inner functions') reads."""
    names: set[str] = set()

    def walk(code: types.CodeType) -> None:
        names.update(code.co_names)
        for c in code.co_consts:
            if isinstance(c, types.CodeType):
                walk(c)

    walk(fn.__code__)
    return names


def _record_fields(cls: type) -> tuple[str, ...]:
    """The fields of a dataclass or a NamedTuple, in order."""
    if dataclasses.is_dataclass(cls):
        return tuple(f.name for f in dataclasses.fields(cls))
    return tuple(cls._fields)  # type: ignore[attr-defined]


def _kind(name: str, ref: str, value: Any, substituted: bool) -> str:
    """What a global ``ref`` of function ``name`` is to the generated module: "module"
    (math, numba), "record", "constant", "function" (of linewalk: emitted too) or "numba"."""
    if isinstance(value, types.ModuleType):
        if value.__name__ not in ("math", "numba"):
            raise ValueError(f"{name} uses module {value.__name__}")
        return "module"
    if isinstance(value, type) and (dataclasses.is_dataclass(value) or hasattr(value, "_fields")):
        return "record"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return "constant"
    if isinstance(value, types.FunctionType) and (
        substituted or value.__module__.startswith("linewalk")
    ):
        return "function"
    if ref == "prange":
        return "numba"
    raise ValueError(f"{name} uses {ref} = {value!r}, which the kernel cannot compile")


@dataclasses.dataclass
class CompiledModule:
    """The generated module: its path, source and compiled functions by name."""

    path: Path
    source: str
    module: types.ModuleType

    def __getattr__(self, name: str) -> Any:
        return getattr(self.module, name)


def _cache_dir() -> Path:
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        tempfile.gettempdir(), "linewalk-numba"
    )
    path = Path(base) / "linewalk-kernels"
    path.mkdir(parents=True, exist_ok=True)
    return path


def _module_text(
    order: list[str],
    emitted: dict[str, str],
    constants: dict[str, Any],
    records: dict[str, tuple[str, ...]],
    parallel: Sequence[str],
) -> str:
    lines = [
        "# generated by linewalk.running.batch.generate from the models' source: do not edit",
        "import math",
        "from collections import namedtuple",
        "import numba",
        "from numba import prange",
        "",
    ]
    for cname, value in sorted(constants.items()):
        lines.append(f"{cname} = {value!r}")
    for rname, fields in sorted(records.items()):
        lines.append(f"{rname} = namedtuple({rname!r}, {list(fields)!r})")
    lines.append("")
    for fname in order:
        # error_model="numpy": a division by zero gives inf/NaN (which the kernel reports)
        # instead of a check before every division
        opts = 'cache=True, error_model="numpy"' + (", parallel=True" if fname in parallel else "")
        lines.append(f"@numba.njit({opts})")
        lines.append(emitted[fname])
        lines.append("")
    return "\n".join(lines)


def compile_functions(
    functions: Sequence[Callable[..., Any]],
    substitutes: dict[str, Callable[..., Any]] | None = None,
    *,
    records_of: Sequence[type] = (),
    parallel: Sequence[str] = (),
    tag: str = "kernel",
) -> CompiledModule:
    """One module of ``functions`` and everything of linewalk they call, with the namespace
    bound to floats, each njit-compiled (``cache=True``; the names in ``parallel`` with
    ``parallel=True`` for their ``numba.prange`` loops).

    ``substitutes`` replaces a called function by name (e.g. a fallback that needs scipy,
    which compiled code cannot call); ``records_of`` are dataclasses to write as namedtuples
    besides those the functions construct (the parameter records they read)."""
    collected = _Collected(dict(substitutes or {}))
    for cls in records_of:
        collected.records[cls.__name__] = _record_fields(cls)
    for fn in functions:
        collected.add(fn, fn.__name__)
    source = _module_text(
        collected.order, collected.emitted, collected.constants, collected.records, parallel
    )
    digest = hashlib.sha1(source.encode("utf-8")).hexdigest()[:16]
    path = _cache_dir() / f"lw_{tag}_{digest}.py"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source, encoding="utf-8")
        os.replace(tmp, path)
    modname = f"_linewalk_generated_{tag}_{digest}"
    module = sys.modules.get(modname)
    if module is None:
        spec = importlib.util.spec_from_file_location(modname, path)
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[modname] = module
        spec.loader.exec_module(module)
    return CompiledModule(path, source, module)


@dataclasses.dataclass
class _Collected:
    """What the generated module holds: each function's float source in dependency order, the
    constants and records they read; ``substitutes`` replace called functions by name."""

    substitutes: dict[str, Callable[..., Any]]
    emitted: dict[str, str] = dataclasses.field(default_factory=dict)
    order: list[str] = dataclasses.field(default_factory=list)
    constants: dict[str, Any] = dataclasses.field(default_factory=dict)
    records: dict[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    origin: dict[str, Any] = dataclasses.field(default_factory=dict)

    def add(self, fn: Callable[..., Any], name: str) -> None:
        """``fn`` as ``name``, after everything of linewalk it calls."""
        if name in self.emitted:
            if self.origin[name] is not fn:
                raise ValueError(f"two functions named {name!r} ({self.origin[name]}, {fn})")
            return
        self.origin[name] = fn
        self.emitted[name] = ""
        g = fn.__globals__
        for ref in sorted(_free_globals(fn)):
            if ref not in g or ref in _NAMESPACE_NAMES:
                continue  # an attribute name, a builtin, or the namespace (rewritten away)
            value = self.substitutes.get(ref, g[ref])
            kind = _kind(name, ref, value, ref in self.substitutes)
            if kind == "record":
                self.records[ref] = _record_fields(value)
            elif kind == "constant":
                self.constants[ref] = value
            elif kind == "function":
                self.add(value, ref)
        self.emitted[name] = float_source(fn, name)
        self.order.append(name)
