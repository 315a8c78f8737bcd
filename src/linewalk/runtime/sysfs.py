"""Numeric sysfs inputs of a real board (IIO-style ``raw × scale + offset``), shared by the
hardware layer and the winding probe."""

from __future__ import annotations

import math
from pathlib import Path

from pydantic import Field

from linewalk.params.base import Record


class SysfsInput(Record):
    """A numeric sysfs file read as ``value × scale + offset`` (unit: that of the quantity)."""

    path: str = Field(min_length=1)
    scale: float = Field(default=1.0, allow_inf_nan=False)
    offset: float = Field(default=0.0, allow_inf_nan=False)


def read_input(spec: SysfsInput | None, default: float) -> float:
    """``spec``'s value; ``default`` without a spec; NaN if the file cannot be read or parsed."""
    if spec is None:
        return default
    try:
        return float(Path(spec.path).read_text().strip()) * spec.scale + spec.offset
    except (OSError, ValueError):
        return math.nan
