"""What the generated kernel calls instead of a model's fallback it cannot compile."""

from __future__ import annotations

import math


def repeated_eigenvalue_step(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    dt: float,
) -> tuple[float, float, float, float]:
    """In place of :func:`linewalk.core.models.thermal._linear2_step_expm` (scipy's expm, for a
    network with (nearly) repeated eigenvalues, which no motor's network has): NaN, which the
    kernel reports as a scenario for the reference simulator."""
    return math.nan, math.nan, math.nan, math.nan
