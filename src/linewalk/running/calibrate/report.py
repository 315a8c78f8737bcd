"""The identifiability report of a fit: intervals, what the data pins, and what would pin the rest.

A parameter is **identified** when its posterior relative standard deviation is at most
:data:`IDENTIFIED_RELATIVE_STD` and the data, not the prior, decided it (posterior σ at most
:data:`DATA_DECIDES_RATIO` of the prior's); **weakly** identified when σ is at most
:data:`WEAK_RELATIVE_STD`; otherwise the log does not pin it and the value stays near the
datasheet's: the report says so rather than giving a confident number. The weakest combination
the data sees (the eigenvector of the data's Fisher matrix with the smallest eigenvalue) names
the parameters that trade off against each other. A value on its fit bound is **at bound**: no
interval (the Jacobian's σ there means nothing), and the file is not to be trusted for it.

The calibration ends with a :class:`Verdict` (:func:`verdict`): ``use``, ``use with care`` or
``do not use``, each with its named reasons.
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
AT_BOUND = "at bound"
USE, USE_WITH_CARE, DO_NOT_USE = "use", "use with care", "do not use"
NUISANCE_CARE_Z, NUISANCE_IMPLAUSIBLE_Z = 2.0, 3.0  # |estimate| in prior σ
CHI2_CARE, CHI2_INCONSISTENT = 1.5, 4.0
#: the held-out check passes when the prediction's RMS is within this factor of the fit's
#: residual RMS plus HELD_OUT_SLACK_K
HELD_OUT_FACTOR, HELD_OUT_SLACK_K = 2.0, 0.2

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
            "relative_std": self.relative_std if math.isfinite(self.relative_std) else None,
            "interval95": list(self.interval95) if self.status != AT_BOUND else None,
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
            "segments": f.segments,
            "starts_at_rest": list(f.starts_at_rest),
            "nuisances": [
                {
                    "name": n.name,
                    "unit": n.unit,
                    "meaning": n.meaning,
                    "value": n.value,
                    "std": n.std,
                    "prior_std": n.prior_std,
                    "at_bound": n.at_bound,
                }
                for n in f.nuisances
            ],
            "held_out_rms_k": _finite_or_none(f.held_out_rms_k),
            "held_out_readings": f.held_out_count,
        }


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _status(std: float) -> str:
    if not math.isfinite(std):
        return AT_BOUND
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
    if fit.starts_at_rest and not fit.starts_at_rest[0]:
        hs, wh = fit.first_start_offsets_k
        out.append(
            "the log does not start at rest (its first flange reading is not the ambient): the "
            f"start state was estimated (housing {hs:+.1f} K from the sensor, winding {wh:+.1f} K "
            "from the housing)"
        )
    bound = [name for name, b in zip(NAMES, fit.at_bound, strict=True) if b]
    bound += [n.name for n in fit.nuisances if n.at_bound]
    if bound:
        out.append(f"at a fit bound (no interval): {', '.join(bound)}")
    for n in fit.nuisances:
        if abs(n.z) > NUISANCE_CARE_Z:
            out.append(
                f"{n.meaning} estimated {n.value:+.3g} {n.unit}, {abs(n.z):.1f} σ of the stated "
                "sensor accuracy"
            )
    return out


def motor_report(fit: MotorFit, housing_time_constant_s: float) -> MotorReport:
    """Classify each parameter of ``fit`` (see the module docstring)."""
    prior, values, std = fit.prior.as_array(), fit.values.as_array(), fit.relative_std
    rows = []
    for (name, unit, meaning), p0, v, s in zip(PARAMETERS, prior, values, std, strict=True):
        status = _status(float(s))
        s = s if math.isfinite(s) else 0.0
        rows.append(
            ParameterReport(
                name=name,
                unit=unit,
                meaning=meaning,
                datasheet=float(p0),
                value=float(v),
                relative_std=float(s) if status != AT_BOUND else math.nan,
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


def _nuisance_lines(f: MotorFit) -> list[str]:
    hot = sum(not r for r in f.starts_at_rest)
    lines = [
        f"{f.segments} segment(s), {f.segments - hot} starting at rest, {hot} from an estimated "
        "state"
        + (
            f"; predicts held-out data within {f.held_out_rms_k:.3f} K RMS "
            f"({f.held_out_count} readings)"
            if math.isfinite(f.held_out_rms_k)
            else ""
        )
        + "."
    ]
    if f.nuisances:
        lines.append(
            "Nuisance parameters (fitted with priors, in the intervals above): "
            + "; ".join(
                f"{n.meaning} {n.value:+.3g} ± {n.std:.2g} {n.unit} (prior σ {n.prior_std:g})"
                for n in f.nuisances
            )
            + "."
        )
    if "current_gain" not in {n.name for n in f.nuisances}:
        lines.append(
            "The current measurement's gain is taken as exact ([sensor_accuracy] "
            "current_gain_std = 0): the values are relative to it (a gain g scales R_th by "
            "(1+g)², C and I_0 by 1/(1+g)², and the flange cannot tell)."
        )
    return [*lines, ""]


@dataclass(frozen=True)
class Verdict:
    """What to do with the calibrated file: :data:`USE`, :data:`USE_WITH_CARE` or
    :data:`DO_NOT_USE`, the reasons, and the values the report calls identified (trustworthy)."""

    verdict: str
    reasons: tuple[str, ...]
    trustworthy: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict,
            "reasons": list(self.reasons),
            "trustworthy": list(self.trustworthy),
        }


def _refusals(rep: MotorReport) -> list[str]:
    f, m = rep.fit, rep.motor
    out = [f"{m}: {w}" for w in rep.warnings if w.startswith(("too flat", "too short", "only "))]
    if f.chi2_reduced > CHI2_INCONSISTENT:
        out.append(f"{m}: inconsistent: reduced χ² {f.chi2_reduced:.1f}")
    if not f.success:
        out.append(f"{m}: the solver did not converge")
    for n in f.nuisances:
        if abs(n.z) > NUISANCE_IMPLAUSIBLE_Z or n.at_bound:
            out.append(
                f"{m}: a nuisance parameter implausible: {n.meaning} {n.value:+.3g} {n.unit} "
                f"({abs(n.z):.1f} σ of the stated sensor accuracy)"
            )
    if not _held_out_passes(f) and f.held_out_rms_k > 3.0 * _held_out_limit_k(f):
        out.append(f"{m}: inconsistent: held-out data predicted within {f.held_out_rms_k:.2f} K")
    return out


def _held_out_limit_k(f: MotorFit) -> float:
    return HELD_OUT_FACTOR * f.residual_rms_k + HELD_OUT_SLACK_K


def _held_out_passes(f: MotorFit) -> bool:
    return not math.isfinite(f.held_out_rms_k) or f.held_out_rms_k <= _held_out_limit_k(f)


def _cautions(rep: MotorReport) -> list[str]:
    f, m = rep.fit, rep.motor
    out = []
    if not rep.identified:
        out.append(f"{m}: no value identified (the file holds the fit's values, none to 5 %)")
    bound = [p.name for p in rep.parameters if p.status == AT_BOUND]
    if bound:
        out.append(f"{m}: at a fit bound: {', '.join(bound)}")
    if f.starts_at_rest and not f.starts_at_rest[0]:
        out.append(f"{m}: the log does not start at rest (start state estimated)")
    if CHI2_CARE < f.chi2_reduced <= CHI2_INCONSISTENT:
        out.append(f"{m}: reduced χ² {f.chi2_reduced:.2f}")
    for n in f.nuisances:
        if NUISANCE_CARE_Z < abs(n.z) <= NUISANCE_IMPLAUSIBLE_Z:
            out.append(f"{m}: {n.meaning} {n.value:+.3g} {n.unit} ({abs(n.z):.1f} σ)")
    if not _held_out_passes(f):
        out.append(
            f"{m}: held-out check: predicted within {f.held_out_rms_k:.2f} K RMS (limit "
            f"{_held_out_limit_k(f):.2f} K)"
        )
    return out


def verdict(reports: list[MotorReport], notes: list[str] | None = None) -> Verdict:
    """``do not use`` with the named refusals (too short, too flat, inconsistent, a nuisance
    parameter implausible, no convergence; the cautions follow them), else ``use with care``
    with the named cautions (and ``notes``: what was cut from the logs), else ``use``."""
    trust = tuple(f"{r.motor}.{name}" for r in reports for name in r.identified)
    refusals = [x for r in reports for x in _refusals(r)]
    cautions = [x for r in reports for x in _cautions(r)] + list(notes or [])
    if refusals:
        return Verdict(DO_NOT_USE, tuple(refusals + cautions), trust)
    if cautions:
        return Verdict(USE_WITH_CARE, tuple(cautions), trust)
    return Verdict(USE, (), trust)


def render_verdict(v: Verdict) -> list[str]:
    lines = [f"## Verdict: {v.verdict}", ""]
    lines += [f"- {reason}" for reason in v.reasons]
    trusted = ", ".join(v.trustworthy) if v.trustworthy else "none"
    lines += ["", f"Trustworthy (identified): {trusted}.", ""]
    return lines


def render_text(
    reports: list[MotorReport], sources: list[str], final: Verdict | None = None
) -> str:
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
            interval, sigma = "—", "—"
            if p.status != AT_BOUND:
                interval = f"{p.interval95[0]:.4g} – {p.interval95[1]:.4g}"
                sigma = f"{100 * p.relative_std:.2f} %"
            lines.append(
                f"| {p.meaning} [{p.unit}] | {p.datasheet:.4g} | {p.value:.4g} | {interval} "
                f"| {sigma} | {p.status} |"
            )
        lines.append("")
        lines += _nuisance_lines(f)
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
    if final is not None:
        lines += render_verdict(final)
    return "\n".join(lines)
