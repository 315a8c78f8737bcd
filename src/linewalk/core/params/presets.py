"""Presets as data files loaded by name (or by path), validated on load like any user file."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

from linewalk.core.params.base import ParameterError, Record, build, suggestion
from linewalk.core.params.records import (
    GearheadParams,
    HousingParams,
    MotorParams,
    RobotParams,
    WireParams,
)

R = TypeVar("R", bound=Record)

KINDS: dict[str, type[Record]] = {
    "motor": MotorParams,
    "gearhead": GearheadParams,
    "robot": RobotParams,
    "housing": HousingParams,
    "wire": WireParams,
}


def available(kind: str) -> list[str]:
    """Names of the bundled presets of one kind ('motor', 'gearhead', 'robot', 'housing', 'wire')."""
    folder = resources.files("linewalk.core.params") / "presets"
    prefix = f"{kind}-"
    return sorted(
        p.name[len(prefix) : -5]
        for p in folder.iterdir()
        if p.name.startswith(prefix) and p.name.endswith(".toml")
    )


def not_utf8(error: UnicodeDecodeError) -> str:
    """The message for a file that is not UTF-8 text: where, and what to do."""
    line = error.object[: error.start].count(b"\n") + 1
    return (
        f"not UTF-8 text: byte 0x{error.object[error.start]:02x} at line {line} (byte "
        f"{error.start}); save the file as UTF-8"
    )


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterError(f"file not found: {path}") from None
    except tomllib.TOMLDecodeError as error:
        raise ParameterError(f"{path}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise ParameterError(f"{path}: {not_utf8(error)}") from None


def load(kind: str, name_or_path: str | Path, base_dir: Path | None = None) -> Any:
    """Load a preset by bundled name, or a TOML file by path (relative to ``base_dir``)."""
    cls = KINDS[kind]
    text = str(name_or_path)
    if text.endswith(".toml"):
        path = Path(text)
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        return build(cls, read_toml(path), str(path))
    names = available(kind)
    if text not in names:
        hint = suggestion(text, names, cutoff=0.4)
        raise ParameterError(
            f"unknown {kind} preset '{text}'{hint} (available: {', '.join(names)})"
        )
    resource = resources.files("linewalk.core.params") / "presets" / f"{kind}-{text}.toml"
    with resource.open("rb") as handle:
        data = tomllib.load(handle)
    return build(cls, data, f"preset {kind}-{text}.toml")


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def dump_toml(data: dict[str, Any], header: str = "") -> str:
    """A record's ``model_dump()`` (scalars, lists and one level of tables) as TOML that
    :func:`read_toml` reads back to the same values; ``header`` becomes leading comments."""
    lines = [f"# {line}" for line in header.splitlines()]
    tables = {k: v for k, v in data.items() if isinstance(v, dict)}
    for key, value in data.items():
        if key not in tables and value is not None:
            lines.append(f"{key} = {_toml_value(value)}")
    for key, table in tables.items():
        lines.append(f"\n[{key}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in table.items() if v is not None)
    return "\n".join(lines) + "\n"
