"""The flange-sensor fault monitor's thresholds, its flag records and the stuck rule's run length
(:mod:`linewalk.control.estimation.faults`, whose docstring describes each fault kind)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class FaultSettings:
    """Thresholds of the flange-sensor fault monitor (see the module docstring for each kind)."""

    plausible_min_c: float = -55.0
    plausible_max_c: float = 125.0
    stale_sample_periods: float = 3.0
    gate_sigma: float = 6.0
    gate_consecutive: int = 2
    stuck_false_alarm_probability: float = 1e-9
    stuck_min_samples: int = 5
    stuck_model_change_sigma: float = 8.0
    cusum_slack: float = 0.5
    cusum_threshold: float = 15.0
    cusum_onset_guard_s: float = 30.0
    band_floor_k: float = 1.0
    band_consecutive: int = 3
    swap_min_difference_k: float = 1.0
    swap_threshold: float = 20.0

    def __post_init__(self) -> None:
        checks = (
            (
                self.plausible_min_c < self.plausible_max_c,
                "plausible_min_c",
                self.plausible_min_c,
                f"below plausible_max_c = {self.plausible_max_c} °C",
            ),
            (
                self.stale_sample_periods >= 1.0,
                "stale_sample_periods",
                self.stale_sample_periods,
                "at least 1",
            ),
            (self.gate_sigma > 0.0, "gate_sigma", self.gate_sigma, "positive"),
            (self.gate_consecutive >= 1, "gate_consecutive", self.gate_consecutive, "at least 1"),
            (
                0.0 < self.stuck_false_alarm_probability < 1.0,
                "stuck_false_alarm_probability",
                self.stuck_false_alarm_probability,
                "in (0, 1)",
            ),
            (
                self.stuck_min_samples >= 2,
                "stuck_min_samples",
                self.stuck_min_samples,
                "at least 2",
            ),
            (self.cusum_slack >= 0.0, "cusum_slack", self.cusum_slack, "non-negative"),
            (self.cusum_threshold > 0.0, "cusum_threshold", self.cusum_threshold, "positive"),
            (self.swap_threshold > 0.0, "swap_threshold", self.swap_threshold, "positive"),
        )
        for ok, name, value, expected in checks:
            if not ok:
                raise ValueError(f"FaultSettings.{name} = {value!r}: expected {expected}")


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
