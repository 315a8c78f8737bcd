"""Least-squares fit of one motor's thermal parameters to its logged flange readings.

Why :func:`scipy.optimize.least_squares`: the problem is a small nonlinear least-squares fit
(five parameters, a few nuisance parameters and a start state per log segment, tens of
thousands of residuals); the parameters must stay positive and within a plausible band
(bounds, its trust-region reflective method); its Jacobian at the solution gives the
covariance and so the confidence intervals and the identifiability report; and scipy is
already a dependency. The model is the plant's exact step replayed over the log
(:mod:`linewalk.running.calibrate.model`), so the Jacobian is taken by finite differences of
that replay.

Parameters are fitted as θ = ln(p / p_datasheet). A weak prior, θ ~ N(0, σ²) with σ =
:data:`PRIOR_RELATIVE_STD` (manufacturing spread and mounting), is added as residual rows: it
keeps a parameter the log cannot see at the datasheet value instead of letting it wander, and
comparing each parameter's posterior spread with the prior's says whether the data or the
prior decided it. Residuals are weighted by the sensor's σ (noise and quantisation,
σ² = σ_n² + q²/12); the covariance is scaled by the data's reduced χ² when that exceeds 1.

**Nuisance parameters** (:data:`~linewalk.running.calibrate.model.NUISANCES`), each with a
zero-mean Gaussian prior of the robot file's ``[sensor_accuracy]`` σ (0: not fitted): the
ambient's offset (the replay's ambient is the logged one + δ), the flange sensor's offset
(reading = sensor state + β), and the current measurement's gain and offset (reading = (1 + g)·I
+ o). A biased input moves them rather than the motor's values, and their uncertainty enters the
motor values' intervals (they are parameters of the same fit). On the rear chopper's rows of a
mean-current log the logged mean is a residual against the model's chopper current: it pins the
rear current sensor's gain.

**Start states.** Each segment (:func:`linewalk.running.calibrate.segments.split`) starts from
its own state: sensor = first reading − β + a, housing = sensor + b, winding = housing + c.
Only a segment that begins its log table with a first reading within :data:`AT_REST_K` of the
ambient is taken as at rest (b, c with a σ of :data:`AT_REST_STD_K`); any other starts hot
(σ :data:`HOUSING_START_STD_K`, :data:`WINDING_START_STD_K`), and the report says so.

A parameter whose fitted value lies on its bound has no interval: it is reported "at bound".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from linewalk.core.params.records import FlangeSensorParams, MotorParams, SensorAccuracyParams
from linewalk.running.calibrate.model import (
    NAMES,
    NUISANCES,
    ChopperLoop,
    Nuisance,
    Replay,
    ThermalValues,
    replay,
    replay_inputs,
    unit_for,
)
from linewalk.running.calibrate.signals import LogError, Segment

PRIOR_RELATIVE_STD = 0.3  # σ of ln(p / p_datasheet)
START_STD_K = 1.0  # σ of the sensor's start state around the segment's first reading
AT_REST_K = 1.5  # a first reading this close to the ambient: the log may start at rest
AT_REST_STD_K = 0.05  # σ of housing − sensor and winding − housing at rest
HOUSING_START_STD_K = 5.0  # the same, not at rest
WINDING_START_STD_K = 15.0
BOUND_FACTOR = 4.0  # each parameter within [p/4, 4p] of the datasheet
NUISANCE_BOUND_STD = 5.0  # each nuisance parameter within ±5 prior σ
START_BOUNDS_K = (10.0, 40.0, 100.0)  # |a|, |b|, |c|
DEFAULT_THERMOMETER_STD_K = 0.5  # winding thermometer (linewalk.core.models.thermometer)


@dataclass(frozen=True)
class MotorFit:
    """What the fit found for one motor: values, the posterior covariance of ln p, the data's own
    information (Fisher matrix of ln p, nuisance and start states eliminated) and the fit's
    quality."""

    motor: str
    prior: ThermalValues
    values: ThermalValues
    covariance_log: np.ndarray  # (5, 5) of ln p, nuisances and start states marginalised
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
    at_bound: tuple[bool, ...] = (False,) * len(NAMES)
    nuisances: tuple[Nuisance, ...] = ()
    segments: int = 1
    starts_at_rest: tuple[bool, ...] = (True,)
    first_start_offsets_k: tuple[float, float] = (0.0, 0.0)  # housing − sensor, winding − housing
    current_count: int = 0
    held_out_rms_k: float = math.nan  # flange residual RMS of the held-out rows (nan: none)
    held_out_count: int = 0

    @property
    def relative_std(self) -> np.ndarray:
        """Posterior standard deviation of each parameter, relative (σ of ln p); NaN at a bound."""
        s = np.sqrt(np.clip(np.diag(self.covariance_log), 0.0, None))
        return np.where(np.asarray(self.at_bound, dtype=bool), np.nan, s)

    @property
    def correlation(self) -> np.ndarray:
        s = self.relative_std
        with np.errstate(invalid="ignore", divide="ignore"):
            c = self.covariance_log / np.outer(s, s)
        return np.nan_to_num(c)


def _sensor_std_k(sensor: FlangeSensorParams) -> float:
    return math.sqrt(sensor.noise_std_k**2 + sensor.resolution_k**2 / 12.0)


@dataclass(frozen=True)
class _Rows:
    """One segment's residual rows and start prior."""

    flange: np.ndarray
    winding: np.ndarray
    current: np.ndarray
    held_out: np.ndarray
    anchor_c: float
    at_rest: bool


def _rows(seg: Segment, motor: str, fit_fraction: float | None) -> _Rows:
    sig = seg.motors[motor]
    keep = np.ones(seg.rows, dtype=bool)
    if fit_fraction is not None:
        keep = seg.time_s <= seg.time_s[0] + fit_fraction * seg.duration_s
    finite_f = np.isfinite(sig.flange_c)
    finite = np.flatnonzero(finite_f)
    ambient = seg.ambient_c[np.isfinite(seg.ambient_c)]
    ambient0 = float(ambient[0]) if ambient.size else math.nan
    anchor = float(sig.flange_c[finite[0]]) if finite.size else ambient0
    near = finite.size > 0 and (seg.time_s[finite[0]] - seg.time_s[0]) <= 60.0
    at_rest = seg.table_start and near and abs(anchor - ambient0) <= AT_REST_K
    chopped = sig.chopped_rows() & np.isfinite(sig.current_a)
    chopped[0] = False
    return _Rows(
        flange=np.flatnonzero(finite_f & keep),
        winding=np.flatnonzero(np.isfinite(sig.winding_c) & keep),
        current=np.flatnonzero(chopped & keep),
        held_out=np.flatnonzero(finite_f & ~keep),
        anchor_c=anchor,
        at_rest=bool(at_rest),
    )


def _nuisance_layout(accuracy: SensorAccuracyParams) -> list[tuple[str, str, str, float]]:
    return [
        (name, unit, meaning, float(getattr(accuracy, field)))
        for name, unit, meaning, field in NUISANCES
        if float(getattr(accuracy, field)) > 0.0
    ]


@dataclass(frozen=True)
class _Problem:
    motor: str
    segments: list[Segment]
    rows: list[_Rows]
    datasheet: MotorParams
    factor: float
    loop: ChopperLoop
    lag_s: float
    sigma_f: float
    sigma_w: float
    sigma_i: float
    nuisance: list[tuple[str, str, str, float]]

    @property
    def n_nuisance(self) -> int:
        return len(self.nuisance)

    def prior_std(self) -> np.ndarray:
        starts = []
        for r in self.rows:
            b, c = (
                (AT_REST_STD_K, AT_REST_STD_K)
                if r.at_rest
                else (HOUSING_START_STD_K, WINDING_START_STD_K)
            )
            starts += [START_STD_K, b, c]
        return np.array([PRIOR_RELATIVE_STD] * len(NAMES) + [n[3] for n in self.nuisance] + starts)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        hi = np.concatenate(
            [
                np.full(len(NAMES), math.log(BOUND_FACTOR)),
                NUISANCE_BOUND_STD * np.array([n[3] for n in self.nuisance]),
                np.tile(START_BOUNDS_K, len(self.rows)),
            ]
        )
        return -hi, hi

    def nuisance_values(self, x: np.ndarray) -> dict[str, float]:
        values = {name: 0.0 for name, _, _, _ in NUISANCES}
        for i, (name, _, _, _) in enumerate(self.nuisance):
            values[name] = float(x[len(NAMES) + i])
        return values

    def runs(self, x: np.ndarray) -> list[tuple[Segment, _Rows, Replay, dict[str, float]]]:
        n_p = len(NAMES)
        p0 = ThermalValues.of_motor(self.datasheet, self.factor).as_array()
        unit = unit_for(ThermalValues.from_array(p0 * np.exp(x[:n_p])), self.datasheet, self.factor)
        nu = self.nuisance_values(x)
        base = n_p + self.n_nuisance
        out = []
        for i, (seg, r) in enumerate(zip(self.segments, self.rows, strict=True)):
            a, b, c = x[base + 3 * i : base + 3 * i + 3]
            lag0 = r.anchor_c - nu["flange_offset_k"] + a
            inputs = replay_inputs(
                unit,
                seg,
                seg.motors[self.motor],
                nu["ambient_offset_k"],
                nu["current_gain"],
                nu["current_offset_a"],
            )
            run = replay(unit, self.loop, inputs, (lag0 + b + c, lag0 + b, lag0), self.lag_s)
            out.append((seg, r, run, nu))
        return out

    def data_residuals(self, x: np.ndarray) -> np.ndarray:
        parts = []
        for seg, r, run, nu in self.runs(x):
            sig = seg.motors[self.motor]
            flange = run.flange_c[r.flange] + nu["flange_offset_k"]
            parts.append((flange - sig.flange_c[r.flange]) / self.sigma_f)
            winding = run.winding_c[r.winding]
            parts.append((winding - sig.winding_c[r.winding]) / self.sigma_w)
            mean = run.chopper_mean_a[r.current]
            logged = (1.0 + nu["current_gain"]) * mean + nu["current_offset_a"]
            parts.append((logged - sig.current_a[r.current]) / self.sigma_i)
        return np.concatenate(parts)

    def held_out(self, x: np.ndarray) -> np.ndarray:
        parts = []
        for seg, r, run, nu in self.runs(x):
            model = run.flange_c[r.held_out] + nu["flange_offset_k"]
            parts.append(model - seg.motors[self.motor].flange_c[r.held_out])
        return np.concatenate(parts) if parts else np.zeros(0)


def _no_chopper(segments: list[Segment], motor: str) -> ChopperLoop:
    """A placeholder loop for segments without chopped rows (it is never evaluated there)."""
    if any(seg.motors[motor].chopped_rows().any() for seg in segments):
        raise ValueError(f"{motor}: the log has chopped rows: fit_motor needs the chopper loop")
    return ChopperLoop(1.0, 1e-3, 0.01, 1e-4, 1.0)


def fit_motor(
    motor: str,
    segments: list[Segment],
    datasheet: MotorParams,
    housing_ambient_factor: float,
    sensor: FlangeSensorParams,
    thermometer_std_k: float = DEFAULT_THERMOMETER_STD_K,
    accuracy: SensorAccuracyParams | None = None,
    loop: ChopperLoop | None = None,
    fit_fraction: float | None = None,
) -> MotorFit:
    """Fit one motor (see the module docstring) over every segment of its logs. ``loop``: the
    rear chopper's constants (needed where a segment has chopped rows); ``fit_fraction``: fit
    only the first ``fit_fraction`` of each segment's time and report the prediction of the rest
    (the held-out check)."""
    accuracy = accuracy if accuracy is not None else SensorAccuracyParams()
    problem = _Problem(
        motor,
        segments,
        [_rows(seg, motor, fit_fraction) for seg in segments],
        datasheet,
        housing_ambient_factor,
        loop if loop is not None else _no_chopper(segments, motor),
        sensor.time_constant_s,
        max(_sensor_std_k(sensor), 1e-3),
        max(thermometer_std_k, 1e-3),
        max(accuracy.current_noise_std_a, 1e-4),
        _nuisance_layout(accuracy),
    )
    prior_std = problem.prior_std()

    def residuals(x: np.ndarray) -> np.ndarray:
        return np.concatenate([problem.data_residuals(x), x / prior_std])

    lo, hi = problem.bounds()
    try:
        result = least_squares(
            residuals, np.zeros(len(lo)), bounds=(lo, hi), method="trf", x_scale=prior_std
        )
    except ValueError as error:  # residuals not finite: an input the checks let through
        sources = ", ".join(sorted({seg.source for seg in segments}))
        raise LogError(f"{sources}: the {motor} motor's fit failed: {error}") from None
    return _summarise(problem, result, prior_std, lo, hi)


def _covariances(
    jac: np.ndarray, n_data: int, free: np.ndarray, prior_std: np.ndarray, scale: float
) -> tuple[np.ndarray, np.ndarray]:
    """(covariance of ln p, the data's Schur-complement information on ln p); the parameters
    at a bound held fixed."""
    n_p, n_x = len(NAMES), jac.shape[1]
    info = jac.T @ jac / scale
    covariance = np.zeros((n_x, n_x))
    idx = np.flatnonzero(free)
    covariance[np.ix_(idx, idx)] = np.linalg.pinv(info[np.ix_(idx, idx)])
    jd = jac[:n_data]
    fisher = jd.T @ jd / scale
    a, b, d = fisher[:n_p, :n_p], fisher[:n_p, n_p:], fisher[n_p:, n_p:]
    d_reg = d + np.diag(1.0 / prior_std[n_p:] ** 2)
    return covariance, a - b @ np.linalg.solve(d_reg, b.T) if n_x > n_p else a


def _summarise(
    problem: _Problem,
    result: Any,
    prior_std: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> MotorFit:
    x = np.asarray(result.x)
    fun = np.asarray(result.fun)
    jac = np.asarray(result.jac)
    n_p, n_x = len(NAMES), len(x)
    n_data = len(fun) - n_x
    span = hi - lo
    at_bound = (np.abs(x - lo) <= 1e-4 * span) | (np.abs(hi - x) <= 1e-4 * span)
    chi2 = float(np.sum(fun[:n_data] ** 2)) / max(n_data - n_x, 1)
    covariance, info_data = _covariances(jac, n_data, ~at_bound, prior_std, max(chi2, 1.0))
    std = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    rows = problem.rows
    n_f = int(sum(len(r.flange) for r in rows))
    flange_res, offset = [], 0
    for r in rows:
        flange_res.append(fun[offset : offset + len(r.flange)])
        offset += len(r.flange) + len(r.winding) + len(r.current)
    flange_res_all = np.concatenate(flange_res) if flange_res else np.zeros(0)
    readings = np.concatenate(
        [
            seg.motors[problem.motor].flange_c[r.flange]
            for seg, r in zip(problem.segments, rows, strict=True)
        ]
    )
    nuisances = tuple(
        Nuisance(
            name,
            unit,
            meaning,
            float(x[n_p + i]),
            float(std[n_p + i]),
            prior,
            bool(at_bound[n_p + i]),
        )
        for i, (name, unit, meaning, prior) in enumerate(problem.nuisance)
    )
    held = problem.held_out(x)
    base = n_p + problem.n_nuisance
    p0 = ThermalValues.of_motor(problem.datasheet, problem.factor)
    return MotorFit(
        motor=problem.motor,
        prior=p0,
        values=ThermalValues.from_array(p0.as_array() * np.exp(x[:n_p])),
        covariance_log=covariance[:n_p, :n_p],
        data_information_log=info_data,
        residual_rms_k=float(np.sqrt(np.mean(flange_res_all**2)) * problem.sigma_f)
        if n_f
        else math.nan,
        flange_count=n_f,
        winding_count=int(sum(len(r.winding) for r in rows)),
        chi2_reduced=chi2,
        duration_s=float(sum(seg.duration_s for seg in problem.segments)),
        flange_range_k=float(np.ptp(readings)) if readings.size else 0.0,
        evaluations=int(result.nfev),
        success=bool(result.success),
        message=str(result.message),
        at_bound=tuple(bool(v) for v in at_bound[:n_p]),
        nuisances=nuisances,
        segments=len(rows),
        starts_at_rest=tuple(r.at_rest for r in rows),
        first_start_offsets_k=(float(x[base + 1]), float(x[base + 2])) if rows else (0.0, 0.0),
        current_count=int(sum(len(r.current) for r in rows)),
        held_out_rms_k=float(np.sqrt(np.mean(held**2))) if held.size else math.nan,
        held_out_count=int(held.size),
    )
