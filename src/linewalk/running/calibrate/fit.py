"""Least-squares fit of one motor's thermal parameters to its logged flange readings.

Why :func:`scipy.optimize.least_squares`: the problem is a small nonlinear least-squares fit
(five parameters and one start temperature per log segment, tens of thousands of residuals);
the parameters must stay positive and within a plausible band (bounds, its trust-region
reflective method); its Jacobian at the solution gives the covariance and so the confidence
intervals and the identifiability report; and scipy is already a dependency. The model is the
plant's exact step replayed over the log (:mod:`linewalk.running.calibrate.model`), so the Jacobian is
taken by finite differences of that replay.

Parameters are fitted as θ = ln(p / p_datasheet). A weak prior, θ ~ N(0, σ²) with σ =
:data:`PRIOR_RELATIVE_STD` (manufacturing spread and mounting), is added as residual rows: it
keeps a parameter the log cannot see at the datasheet value instead of letting it wander, and
comparing each parameter's posterior spread with the prior's says whether the data or the
prior decided it. Residuals are weighted by the sensor's σ (noise and quantisation,
σ² = σ_n² + q²/12); the covariance is scaled by the data's reduced χ² when that exceeds 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from linewalk.core.params.records import FlangeSensorParams, MotorParams
from linewalk.running.calibrate.model import NAMES, ThermalValues, first_reading_c, replay, unit_for
from linewalk.running.calibrate.signals import Segment

PRIOR_RELATIVE_STD = 0.3  # σ of ln(p / p_datasheet)
START_STD_K = 1.0  # σ of the start temperature around the first reading
BOUND_FACTOR = 4.0  # each parameter within [p/4, 4p] of the datasheet
START_BOUND_K = 10.0
DEFAULT_THERMOMETER_STD_K = 0.5  # winding thermometer (linewalk.core.models.thermometer)


@dataclass(frozen=True)
class MotorFit:
    """What the fit found for one motor: values, the posterior covariance of ln p, the data's own
    information (Fisher matrix of ln p, start temperatures eliminated) and the fit's quality."""

    motor: str
    prior: ThermalValues
    values: ThermalValues
    covariance_log: np.ndarray  # (5, 5) of ln p, the start temperatures marginalised
    data_information_log: np.ndarray  # (5, 5) Schur complement of the data's Fisher matrix
    residual_rms_k: float
    flange_count: int
    winding_count: int
    chi2_reduced: float
    duration_s: float
    flange_range_k: float
    evaluations: int
    success: bool
    message: str

    @property
    def relative_std(self) -> np.ndarray:
        """Posterior standard deviation of each parameter, relative (σ of ln p)."""
        return np.sqrt(np.clip(np.diag(self.covariance_log), 0.0, None))

    @property
    def correlation(self) -> np.ndarray:
        s = self.relative_std
        with np.errstate(invalid="ignore", divide="ignore"):
            c = self.covariance_log / np.outer(s, s)
        return np.nan_to_num(c)


def _sensor_std_k(sensor: FlangeSensorParams) -> float:
    return math.sqrt(sensor.noise_std_k**2 + sensor.resolution_k**2 / 12.0)


def fit_motor(
    motor: str,
    segments: list[Segment],
    datasheet: MotorParams,
    housing_ambient_factor: float,
    sensor: FlangeSensorParams,
    thermometer_std_k: float = DEFAULT_THERMOMETER_STD_K,
) -> MotorFit:
    """Fit one motor (see the module docstring) over every segment of its logs."""
    prior = ThermalValues.of_motor(datasheet, housing_ambient_factor)
    p0 = prior.as_array()
    n_p = len(NAMES)
    sigma_f = max(_sensor_std_k(sensor), 1e-3)
    sigma_w = max(thermometer_std_k, 1e-3)
    starts = [first_reading_c(seg.motors[motor], seg) for seg in segments]
    rows_f = [np.flatnonzero(np.isfinite(seg.motors[motor].flange_c)) for seg in segments]
    rows_w = [np.flatnonzero(np.isfinite(seg.motors[motor].winding_c)) for seg in segments]
    lag = sensor.time_constant_s

    def data_residuals(x: np.ndarray) -> np.ndarray:
        values = ThermalValues.from_array(p0 * np.exp(x[:n_p]))
        unit = unit_for(values, datasheet, housing_ambient_factor)
        parts = []
        for i, seg in enumerate(segments):
            sig = seg.motors[motor]
            run = replay(unit, seg, sig, starts[i] + x[n_p + i], lag)
            parts.append((run.flange_c[rows_f[i]] - sig.flange_c[rows_f[i]]) / sigma_f)
            parts.append((run.winding_c[rows_w[i]] - sig.winding_c[rows_w[i]]) / sigma_w)
        return np.concatenate(parts)

    def residuals(x: np.ndarray) -> np.ndarray:
        prior_rows = np.concatenate([x[:n_p] / PRIOR_RELATIVE_STD, x[n_p:] / START_STD_K])
        return np.concatenate([data_residuals(x), prior_rows])

    n_x = n_p + len(segments)
    lo = np.concatenate([np.full(n_p, -math.log(BOUND_FACTOR)), np.full(len(segments), -10.0)])
    hi = -lo
    lo[n_p:], hi[n_p:] = -START_BOUND_K, START_BOUND_K
    result = least_squares(residuals, np.zeros(n_x), bounds=(lo, hi), method="trf", x_scale=1.0)
    jac = np.asarray(result.jac)
    n_data = len(result.fun) - n_x
    jd = jac[:n_data]
    data_cost = float(np.sum(result.fun[:n_data] ** 2))
    dof = max(n_data - n_x, 1)
    chi2 = data_cost / dof
    scale = max(chi2, 1.0)
    info_full = jac.T @ jac / scale
    covariance = np.linalg.pinv(info_full)[:n_p, :n_p]
    fisher = jd.T @ jd / scale
    # the data's information on ln p with the start temperatures eliminated (Schur complement)
    a, b, d = fisher[:n_p, :n_p], fisher[:n_p, n_p:], fisher[n_p:, n_p:]
    d_reg = d + np.eye(len(segments)) / START_STD_K**2
    info_data = a - b @ np.linalg.solve(d_reg, b.T)
    flange_sel = [seg.motors[motor].flange_c[r] for seg, r in zip(segments, rows_f, strict=True)]
    readings = np.concatenate(flange_sel) if flange_sel else np.zeros(0)
    n_f = int(sum(len(r) for r in rows_f))
    flange_parts, offset = [], 0
    for r_f, r_w in zip(rows_f, rows_w, strict=True):
        flange_parts.append(result.fun[offset : offset + len(r_f)])
        offset += len(r_f) + len(r_w)
    flange_res = np.concatenate(flange_parts) if flange_parts else np.zeros(0)
    return MotorFit(
        motor=motor,
        prior=prior,
        values=ThermalValues.from_array(p0 * np.exp(result.x[:n_p])),
        covariance_log=covariance,
        data_information_log=info_data,
        residual_rms_k=float(np.sqrt(np.mean(flange_res**2)) * sigma_f) if n_f else math.nan,
        flange_count=n_f,
        winding_count=int(sum(len(r) for r in rows_w)),
        chi2_reduced=chi2,
        duration_s=float(sum(seg.duration_s for seg in segments)),
        flange_range_k=float(np.ptp(readings)) if readings.size else 0.0,
        evaluations=int(result.nfev),
        success=bool(result.success),
        message=str(result.message),
    )
