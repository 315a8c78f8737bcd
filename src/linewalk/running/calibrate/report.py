"""The identifiability report of a fit: intervals, what the data pins, and what would pin the rest.

A parameter is **identified** when its posterior relative standard deviation is at most
:data:`IDENTIFIED_RELATIVE_STD` and the data, not the prior, decided it (posterior σ at most
:data:`DATA_DECIDES_RATIO` of the prior's); **weakly** identified when σ is at most
:data:`WEAK_RELATIVE_STD`; otherwise the log does not pin it and the value stays near the
datasheet's: the report says so rather than giving a confident number. The weakest combination
the data sees (the eigenvector of the data's Fisher matrix with the smallest eigenvalue) names
the parameters that trade off against each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from linewalk.running.calibrate.fit import PRIOR_RELATIVE_STD, MotorFit
from linewalk.running.calibrate.model import NAMES, PARAMETERS

IDENTIFIED_RELATIVE_STD = 0.015  # 3.3σ inside ±5 %
WEAK_RELATIVE_STD = 0.1
DATA_DECIDES_RATIO = 0.2
Z95 = 1.959964
MIN_FLANGE_RANGE_K = 2.0  # below this a log is "flat"
#: fewer usable flange readings of a motor than this: nothing can be fitted (an error, not a
#: warning: :func:`linewalk.running.calibrate.output.calibrate` writes no robot file then)
MIN_FLANGE_READINGS = 10
MIN_DURATION_TIME_CONSTANTS = 1.0  # a log shorter than one housing time constant is "short"

IDENTIFIED, WEAK, NOT_PINNED = "identified", "weakly identified", "not pinned by the log"

ADVICE = {
    "winding_housing_resistance_k_per_w": (
        "the flange sees R_th1 only through R(T_w)'s temperature coefficient and the winding "
        "mode's shape; winding-thermometer readings during holds pin it"
    ),
    "housing_ambient_resistance_k_per_w": (
        "a long steady load or a hold longer than the housing's time constant (steady rise "
        "= P·R_th2)"
    ),
    "winding_capacity_j_per_k": (
        "current steps of a few amperes followed by a hold with the winding thermometer (the "
        "winding mode decays in tens of seconds, behind the flange's lag)"
    ),
    "housing_capacity_j_per_k": (
        "heating and cool-down transients: a climb followed by a hold of one housing time "
        "constant or more"
    ),
    "no_load_current_a": (
        "motion at low current over a range of speeds (the no-load loss scales with |ω|, "
        "the copper loss with I²)"
    ),
}


@dataclass(frozen=True)
class ParameterReport:
    name: str
    unit: str
    meaning: str
    datasheet: float
    value: float
    relative_std: float
    interval95: tuple[float, float]
    status: str
    advice: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "meaning": self.meaning,
            "datasheet": self.datasheet,
            "value": self.value,
            "relative_std": self.relative_std,
            "interval95": list(self.interval95),
            "status": self.status,
            "advice": self.advice,
        }


@dataclass(frozen=True)
class MotorReport:
    motor: str
    fit: MotorFit
    parameters: tuple[ParameterReport, ...]
    weakest_direction: tuple[tuple[str, float], ...]  # (name, weight) of the weakest combination
    warnings: tuple[str, ...]

    @property
    def identified(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters if p.status == IDENTIFIED)

    def to_dict(self) -> dict[str, Any]:
        f = self.fit
        return {
            "motor": self.motor,
            "parameters": [p.to_dict() for p in self.parameters],
            "correlation": {
                a: {b: round(float(f.correlation[i, j]), 4) for j, b in enumerate(NAMES)}
                for i, a in enumerate(NAMES)
            },
            "weakest_direction": dict(self.weakest_direction),
            "warnings": list(self.warnings),
            "flange_readings": f.flange_count,
            "winding_readings": f.winding_count,
            "residual_rms_k": f.residual_rms_k if math.isfinite(f.residual_rms_k) else None,
            "chi2_reduced": f.chi2_reduced,
            "duration_s": f.duration_s,
            "flange_range_k": f.flange_range_k,
            "solver": {"evaluations": f.evaluations, "success": f.success, "message": f.message},
        }


def _status(std: float) -> str:
    if std <= IDENTIFIED_RELATIVE_STD and std <= DATA_DECIDES_RATIO * PRIOR_RELATIVE_STD:
        return IDENTIFIED
    if std <= WEAK_RELATIVE_STD:
        return WEAK
    return NOT_PINNED


def _warnings(fit: MotorFit, housing_time_constant_s: float) -> list[str]:
    out = []
    if fit.flange_count < MIN_FLANGE_READINGS:
        out.append(f"only {fit.flange_count} flange readings: nothing can be fitted")
    if fit.flange_range_k < MIN_FLANGE_RANGE_K:
        out.append(
            f"too flat: the flange readings span {fit.flange_range_k:.2f} K (at least "
            f"{MIN_FLANGE_RANGE_K:g} K of heating or cooling is needed to see the parameters)"
        )
    if fit.duration_s < MIN_DURATION_TIME_CONSTANTS * housing_time_constant_s:
        out.append(
            f"too short: {fit.duration_s:.0f} s of log, less than the housing's time constant "
            f"of {housing_time_constant_s:.0f} s (R_th2 and C_s cannot be told apart)"
        )
    if fit.chi2_reduced > 4.0:
        out.append(
            f"the model does not explain the readings: reduced χ² {fit.chi2_reduced:.1f} "
            "(expected ≈ 1 with the sensor's noise); check the ambient and the currents"
        )
    if not fit.success:
        out.append(f"the solver did not converge: {fit.message}")
    return out


def motor_report(fit: MotorFit, housing_time_constant_s: float) -> MotorReport:
    """Classify each parameter of ``fit`` (see the module docstring)."""
    prior, values, std = fit.prior.as_array(), fit.values.as_array(), fit.relative_std
    rows = []
    for (name, unit, meaning), p0, v, s in zip(PARAMETERS, prior, values, std, strict=True):
        status = _status(float(s))
        rows.append(
            ParameterReport(
                name=name,
                unit=unit,
                meaning=meaning,
                datasheet=float(p0),
                value=float(v),
                relative_std=float(s),
                interval95=(float(v * math.exp(-Z95 * s)), float(v * math.exp(Z95 * s))),
                status=status,
                advice="" if status == IDENTIFIED else ADVICE[name],
            )
        )
    eigenvalues, vectors = np.linalg.eigh(fit.data_information_log)
    weakest = vectors[:, int(np.argmin(eigenvalues))]
    weakest = weakest * (1.0 if weakest[np.argmax(np.abs(weakest))] > 0 else -1.0)
    direction = tuple(
        (name, round(float(w), 3))
        for name, w in sorted(zip(NAMES, weakest, strict=True), key=lambda nw: -abs(nw[1]))
        if abs(w) >= 0.1
    )
    return MotorReport(
        fit.motor, fit, tuple(rows), direction, tuple(_warnings(fit, housing_time_constant_s))
    )


def render_text(reports: list[MotorReport], sources: list[str]) -> str:
    """The report as Markdown text (what ``linewalk calibrate`` prints and writes)."""
    lines = ["# Calibration report", "", "Logs: " + ", ".join(sources), ""]
    for rep in reports:
        f = rep.fit
        lines += [
            f"## {rep.motor} motor",
            "",
            f"{f.flange_count} flange readings over {f.duration_s:.0f} s "
            f"(range {f.flange_range_k:.1f} K), {f.winding_count} winding-thermometer readings; "
            f"residual RMS {f.residual_rms_k:.3f} K, reduced χ² {f.chi2_reduced:.2f}.",
            "",
            "| parameter | datasheet | fitted | 95 % interval | σ | status |",
            "|:---|---:|---:|:---|---:|:---|",
        ]
        for p in rep.parameters:
            lines.append(
                f"| {p.meaning} [{p.unit}] | {p.datasheet:.4g} | {p.value:.4g} | "
                f"{p.interval95[0]:.4g} – {p.interval95[1]:.4g} | {100 * p.relative_std:.2f} % "
                f"| {p.status} |"
            )
        lines.append("")
        weak = [p for p in rep.parameters if p.status != IDENTIFIED]
        if weak:
            lines.append("What would pin the rest:")
            lines += [f"- {p.meaning}: {p.advice}" for p in weak]
            lines.append("")
        combo = " ".join(f"{w:+.2f}·ln {name}" for name, w in rep.weakest_direction)
        lines += [f"The log sees least of the combination {combo}.", ""]
        if rep.warnings:
            lines += [f"**Warning:** {w}" for w in rep.warnings]
            lines.append("")
    return "\n".join(lines)
