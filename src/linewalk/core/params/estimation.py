"""The estimators' settings: the observer's tuning (:mod:`linewalk.control.estimation.observer`)
the flange-sensor fault monitor's thresholds (:mod:`linewalk.control.estimation.faults`) and the
model-mismatch test's (:mod:`linewalk.control.estimation.mismatch`)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class ObserverTuning:
    """Uncertainties the filter is tuned for, and its fallback policy."""

    parameter_uncertainty: float = 0.2  # relative error of every R_th and C covered by Q [-]
    heat_uncertainty: float = 0.05  # relative error of the heat input (currents, RMS) [-]
    correlation_time_s: float = 60.0  # how long a rate error persists, for Q [s]
    process_floor_k_per_s: float = 2e-4  # unmodelled rate error on each node [K/s]
    initial_common_std_k: float = 10.0  # all three states off together [K]
    initial_winding_std_k: float = 2.0  # winding apart from the common mode [K]
    initial_housing_std_k: float = 2.0  # housing apart from the common mode [K]
    initial_sensor_std_k: float = 0.3  # lagged sensor state apart from the common mode [K]
    fallback_margin_rate_k_per_s: float = 1.0 / 120.0  # margin growth after a fault [K/s]
    fallback_margin_max_k: float = 10.0  # cap of that growth [K]
    rollback_window_s: float = 1800.0  # history kept to roll back to before a fault [s]
    band_settle_s: float = 300.0  # when the model-only reference is anchored [s]

    def __post_init__(self) -> None:
        for name in (
            "parameter_uncertainty",
            "heat_uncertainty",
            "process_floor_k_per_s",
            "fallback_margin_rate_k_per_s",
            "fallback_margin_max_k",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"ObserverTuning.{name} = {getattr(self, name)!r}: expected ≥ 0")
        for name in (
            "correlation_time_s",
            "initial_common_std_k",
            "initial_winding_std_k",
            "initial_housing_std_k",
            "initial_sensor_std_k",
            "rollback_window_s",
            "band_settle_s",
        ):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"ObserverTuning.{name} = {getattr(self, name)!r}: expected > 0")


@dataclass(frozen=True, slots=True)
class MismatchSettings:
    """The observer's model-mismatch test (:mod:`linewalk.control.estimation.mismatch`): a
    batch-means t-test on each motor's normalised flange innovations.

    The innovations are grouped into batches of ``batch_s``; over the last ``batches`` batch
    means, t = mean / (σ̂/√n) with σ̂² the von Neumann estimate ½·mean((m_{j+1} − m_j)²), which
    a slow bias does not inflate. ``model_mismatch`` is raised when |t| ≥ ``t_threshold`` and
    the mean is at least ``min_bias`` (in innovation σ) off zero. At 5.0 with 19 degrees of
    freedom a test's two-sided false-alarm probability is 7.9e-5 (Student's t); one test per
    batch (30 an hour) gives at most 2.4e-3 false alarms per motor-hour (a union bound; the
    overlapping windows are strongly correlated, and the filter's innovations are negatively
    correlated, which makes σ̂ overestimate the batch means' spread: on the datasheet robot
    |t| stays below 1 on the reference mission, on ±2 % robots below 2, and the bias below
    0.005 σ, half ``min_bias``)."""

    batch_s: float = 120.0
    batches: int = 20
    t_threshold: float = 5.0
    min_bias: float = 0.01
    min_batch_samples: int = 10

    def __post_init__(self) -> None:
        for name, unit in (("batch_s", " s"), ("t_threshold", ""), ("min_bias", " σ")):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 < value < float("inf")):
                raise ValueError(
                    f"MismatchSettings.{name} = {value!r}{unit}: expected a positive finite value"
                )
        for name, least in (("batches", 3), ("min_batch_samples", 1)):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= least):
                raise ValueError(
                    f"MismatchSettings.{name} = {value!r}: expected an integer of at least {least}"
                )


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
class LearningTuning:
    """The online learning of each motor's R_th1 and R_th2
    (:mod:`linewalk.control.estimation.learning`): noise levels, the divergence test and when a
    learned value is used. The prior's σ and the band come from the robot file's
    ``[motor_tolerance]`` (:class:`~linewalk.core.params.records.MotorToleranceParams`)."""

    drift_per_sqrt_h: float = 0.01  # σ of each log-parameter's random walk per √h [-]
    winding_rate_std_k_per_s: float = 2e-3  # unmodelled rate of the winding node [K/s]
    housing_rate_std_k_per_s: float = 2e-4  # unmodelled rate of the housing node [K/s]
    initial_common_std_k: float = 10.0  # the nodes' start, all together [K]
    gate_sigmas: float = 10.0  # a reading this many innovation σ off is not used
    #: divergence: the mean normalised innovation squared ν²/(S + floor²) over the last
    #: ``divergence_window`` flange samples above ``divergence_nis`` makes the learning fall
    #: back. A consistent filter's mean is below 1 (χ² with 300 degrees of freedom over 300:
    #: P(mean > 25) is nil); the floor ``divergence_floor_k`` is the misfit tolerated of a
    #: model clamped at its band's edge, so the bound trips at an RMS innovation of ≈ 2.5 K
    divergence_window: int = 300
    divergence_nis: float = 25.0
    divergence_floor_k: float = 0.5
    retune_fraction: float = 0.005  # the observer's filter takes a learned value moved this far
    min_time_constant_s: float = 1.0  # the time constants' plausible range [s]
    max_time_constant_s: float = 36000.0

    def __post_init__(self) -> None:
        for name in (
            "drift_per_sqrt_h",
            "winding_rate_std_k_per_s",
            "housing_rate_std_k_per_s",
            "retune_fraction",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"LearningTuning.{name} = {value!r}: expected a finite value ≥ 0")
        for name in (
            "initial_common_std_k",
            "gate_sigmas",
            "divergence_nis",
            "divergence_floor_k",
            "min_time_constant_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"LearningTuning.{name} = {value!r}: expected a finite value > 0")
        if not (isinstance(self.divergence_window, int) and self.divergence_window >= 2):
            raise ValueError(
                f"LearningTuning.divergence_window = {self.divergence_window!r}: expected an "
                "integer of at least 2 samples"
            )
        if not self.max_time_constant_s > self.min_time_constant_s:
            raise ValueError(
                f"LearningTuning.max_time_constant_s = {self.max_time_constant_s!r} s: expected "
                f"above min_time_constant_s = {self.min_time_constant_s!r} s"
            )
