"""The rear brake chopper's current waveform as tables: mean/peak and rms²/peak² over duty, one
table per rear-winding temperature bucket (τ = L/(R(T_w2) + R_z) moves the RMS-to-mean ratio:
a single τ at a nominal temperature under-predicted the rear's heating by enough to move ΔT by
≈ 0.5 K)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from linewalk.core.drivetrain import MotorUnit
from linewalk.core.models.channels import chopper_waveform
from linewalk.core.params.records import BrakeChopperParams

#: spacing of the chopper tables' rear-winding temperatures [K] and points of their uniform grids
CHOPPER_TABLE_STEP_K = 5.0
CHOPPER_GRID_POINTS = 256


@dataclass(frozen=True, slots=True)
class ChopperTable:
    """The rear chopper's mean/peak and rms²/peak² over duty at one winding temperature, and
    the same on uniform grids (plain lists) for the predictor's inner loop."""

    mean: np.ndarray  # over duty 0 … max duty
    rms_sq: np.ndarray
    mean_top: float
    rms_top: float
    mean_step: float
    rms_step: float
    rms_sq_of_mean: list[float]  # on a uniform grid of mean/peak, 0 … mean_top
    mean_of_rms_sq: list[float]  # on a uniform grid of rms²/peak², 0 … rms_top

    @staticmethod
    def build(
        unit: MotorUnit, chopper: BrakeChopperParams, winding_c: float, max_duty: float
    ) -> ChopperTable:
        tau = unit.inductance_h / (unit.resistance_ohm(float(winding_c)) + chopper.resistance_ohm)
        waves = [
            chopper_waveform(float(u), tau, 1.0 / chopper.pwm_frequency_hz)
            for u in np.linspace(0.0, max_duty, 400)
        ]
        mean = np.array([w.mean_per_peak for w in waves])
        rms_sq = np.array([w.rms_sq_per_peak_sq for w in waves])
        n = CHOPPER_GRID_POINTS
        mtop, rtop = float(mean[-1]), float(rms_sq[-1])
        return ChopperTable(
            mean,
            rms_sq,
            mtop,
            rtop,
            mtop / (n - 1),
            rtop / (n - 1),
            np.interp(np.linspace(0.0, mtop, n), mean, rms_sq).tolist(),
            np.interp(np.linspace(0.0, rtop, n), rms_sq, mean).tolist(),
        )

    def mean_cap_a(self, peak_a: float, rated_sq_a2: float) -> float:
        """Largest mean current within the duty cap and the RMS rating (``rated_sq_a2``: the
        rated current squared [A²]) at peak current ``peak_a``, on the uniform grid [A]."""
        if not peak_a > 0.0:
            return 0.0
        ratio = rated_sq_a2 / (peak_a * peak_a)
        if ratio >= self.rms_top:
            return self.mean_top * peak_a
        mean_of_rms = self.mean_of_rms_sq
        u = ratio / self.rms_step
        j = int(u)
        return (mean_of_rms[j] + (u - j) * (mean_of_rms[j + 1] - mean_of_rms[j])) * peak_a

    def rms_sq_per_peak_sq(self, mean_per_peak: float) -> float:
        """rms²/peak² of the waveform whose mean/peak is ``mean_per_peak``, on the uniform grid
        (beyond it: in proportion to the mean) [-]."""
        u = mean_per_peak / self.mean_step
        j = int(u)
        if j >= CHOPPER_GRID_POINTS - 1:
            return self.rms_top * mean_per_peak / self.mean_top
        rms_of_mean = self.rms_sq_of_mean
        return rms_of_mean[j] + (u - j) * (rms_of_mean[j + 1] - rms_of_mean[j])


class ChopperTables:
    """The tables at rear-winding temperatures from about 20 K below ambient to 20 K above the
    hotter of the motor's rating and the supervisor's winding stop, every
    :data:`CHOPPER_TABLE_STEP_K`."""

    def __init__(
        self, unit: MotorUnit, chopper: BrakeChopperParams, ambient_c: float, top_c: float
    ) -> None:
        self.first_c = ambient_c - CHOPPER_TABLE_STEP_K * round(20.0 / CHOPPER_TABLE_STEP_K)
        self.tables = [
            ChopperTable.build(unit, chopper, t, chopper.max_duty)
            for t in np.arange(self.first_c, top_c + CHOPPER_TABLE_STEP_K, CHOPPER_TABLE_STEP_K)
        ]

    def at(self, rear_winding_c: float) -> ChopperTable:
        """The table nearest the rear winding's temperature [°C] (clipped to the range)."""
        j = int((rear_winding_c - self.first_c) / CHOPPER_TABLE_STEP_K + 0.5)
        return self.tables[min(max(j, 0), len(self.tables) - 1)]
