"""Flange temperature sensor: first-order lag, sample-and-hold, noise and quantisation."""

from __future__ import annotations

import math


def lag_update(lagged_c: float, true_c: float, dt_s: float, time_constant_s: float) -> float:
    """Exact first-order lag over dt_s for a constant input [°C]."""
    if time_constant_s <= 0.0:
        return true_c
    return true_c + (lagged_c - true_c) * math.exp(-dt_s / time_constant_s)


def quantise(value: float, resolution: float) -> float:
    """Round to the sensor's resolution (e.g. 0.0625 K for a 12-bit DS18B20)."""
    if resolution <= 0.0:
        return value
    return round(value / resolution) * resolution
