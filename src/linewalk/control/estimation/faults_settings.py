"""The flange-sensor fault monitor's thresholds, its flag records and the stuck rule's run length
(:mod:`linewalk.control.estimation.faults`, whose docstring describes each fault kind)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class FaultRecord:
    """One raised flag: which sensor, what kind, when [s] and why."""

    motor: str
    kind: str
    time_s: float
    suspect_since_s: float
    detail: str


def identical_run_for_stuck(
    noise_std_k: float, resolution_k: float, false_alarm_probability: float
) -> int | None:
    """Identical consecutive readings that a healthy sensor produces with the given probability.

    Two consecutive quantised readings of a constant temperature with Gaussian noise σ and step
    q are equal with probability ≈ q/(√(4π)·σ) (their difference has std σ√2). Returns None when
    that is not small (noise below the resolution): then only the model-based rule applies.
    """
    if noise_std_k <= 0.0:
        return None
    p_equal = resolution_k / (math.sqrt(4.0 * math.pi) * noise_std_k) if resolution_k > 0.0 else 0.0
    if p_equal >= 0.5:
        return None
    if p_equal <= 0.0:
        return 3
    return max(3, math.ceil(math.log(false_alarm_probability) / math.log(p_equal)) + 1)
