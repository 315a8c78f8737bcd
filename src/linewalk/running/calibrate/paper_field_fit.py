"""A least-squares fit of a few estimated parameters to the paper's four field numbers
(issue 13, item 4; the readings: :mod:`linewalk.running.calibrate.paper_field`).

What is fitted is FITTED to the paper, not measured: the paper publishes its figures, not a
log. The parameters are among the estimated ones (docs/parameters.md: no published figure);
datasheet values stay. The fit is :func:`scipy.optimize.least_squares` as in
:mod:`linewalk.running.calibrate.fit`, here on four residuals (model − paper in K) through two whole
simulated missions per evaluation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from linewalk.core.mission import Mission
from linewalk.core.params.records import MotorParams
from linewalk.running.calibrate.paper_field import deviations_c, field_readings, run_pair


@dataclass(frozen=True)
class FieldParameter:
    """One estimated quantity the fit may move: where it lives, its reference value (the
    reference example's) and the range that is physically plausible for it."""

    name: str
    unit: str
    reference: float
    low: float
    high: float
    why: str


_P = FieldParameter
#: The estimated values the fit may move (datasheet values stay); reference = the reference
#: example's value, ranges from docs/parameters.md.
FIELD_PARAMETERS: tuple[FieldParameter, ...] = (
    _P("ambient_temperature_c", "°C", 38.0, 25.0, 40.0,
       "the field day's air: the paper does not give it (a Hunan summer day: 25-40 °C)"),
    _P("housing_ambient_thermal_resistance_factor", "1", 1.0, 0.5, 3.0,
       "R_th2,mod / R_th2: the motor mounted in the robot's arm, not on the datasheet's plastic "
       "plate (eq. 8: down to 0.5 on metal; enclosed in the arm's cover, up to 3)"),
    _P("thermal_time_constant_motor_s", "s", 809.0, 404.5, 2427.0,
       "τ_s of the motor as mounted (C_s = τ_s/R_th2, 0.5-3 × the datasheet's 809 s): the "
       "flange, the arm and the encoder heat with the housing"),
    _P("centre_of_mass_below_wire_m", "m", 0.015, 0.0, 0.05,
       "the robot's estimate; it sets the servo drives' load split front/rear"),
    _P("regen_conduction_resistance_ohm", "Ω", 0.5, 0.2, 3.0,
       "the boost stage's inductor, switch, shunt and wiring: sets the front's hard current"),
    _P("descent_speed_m_per_s", "m/s", 0.3, 0.3, 1.0,
       "the unpowered descent's speed (an estimate, 0.3-1.0 m/s)"),
    _P("brake_resistance_ohm", "Ω", 0.5, 0.25, 1.0,
       "R_Z, the rear chopper's resistor (an estimate): how steep a descent the rear can hold "
       "unpowered before the servo amplifiers must brake"),
    _P("tower_117_elevation_m", "m", 130.0, 110.0, 145.0,
       "the ledger's estimate of #117 (#116-#117 below #115-#116's 55 m drop, #117 below #118)"),
    _P("tower_118_elevation_m", "m", 150.0, 122.0, 170.0,
       "the ledger's estimate of #118 (above #117, below #119's 190 m)"),
)  # fmt: skip
#: The six the example's fit moves; the ambient, the descent speed and #117 stay the
#: reference example's (the four numbers cannot pin nine values; these six each move one).
FITTED_NAMES: tuple[str, ...] = (
    "housing_ambient_thermal_resistance_factor",
    "thermal_time_constant_motor_s",
    "centre_of_mass_below_wire_m",
    "regen_conduction_resistance_ohm",
    "brake_resistance_ohm",
    "tower_118_elevation_m",
)
#: Where the example's fit started (benchmarks/paper_field.py --fit): a point found by hand
#: (one value at a time) where all four numbers were within 1.2 K. The reference example's
#: values are 0.58 K at #117 against 8.8 K, and a first fit without R_Z and #118 stalled 2.4 K
#: short there (docs/calibration.md, "The fit").
FIT_START: dict[str, float] = {
    "housing_ambient_thermal_resistance_factor": 2.846,
    "thermal_time_constant_motor_s": 919.0,
    "centre_of_mass_below_wire_m": 0.0352,
    "regen_conduction_resistance_ohm": 2.8,
    "brake_resistance_ohm": 0.333,
    "tower_118_elevation_m": 132.0,
}
_BY_NAME = {p.name: p for p in FIELD_PARAMETERS}


def field_mission(base: Mission, ledger_text: str, values: dict[str, float]) -> Mission:
    """``base`` with the field parameters set (unknown names are an error)."""
    from linewalk.core.line.ledger import parse_ledger

    unknown = sorted(set(values) - set(_BY_NAME))
    if unknown:
        raise KeyError(f"unknown field parameters {unknown}; expected some of {sorted(_BY_NAME)}")
    v = {p.name: p.reference for p in FIELD_PARAMETERS} | values
    regen = base.robot.regen_converter.model_copy(
        update={"conduction_resistance_ohm": v["regen_conduction_resistance_ohm"]}
    )
    chopper = base.robot.brake_chopper.model_copy(
        update={"resistance_ohm": v["brake_resistance_ohm"]}
    )
    robot = base.robot.model_copy(
        update={
            "brake_chopper": chopper,
            "housing_ambient_thermal_resistance_factor": v[
                "housing_ambient_thermal_resistance_factor"
            ],
            "centre_of_mass_below_wire_m": v["centre_of_mass_below_wire_m"],
            "descent_speed_m_per_s": v["descent_speed_m_per_s"],
            "regen_converter": regen,
        }
    )

    def motor(m: MotorParams) -> MotorParams:
        tau = v["thermal_time_constant_motor_s"]
        return m.model_copy(update={"thermal_time_constant_motor_s": tau})

    config = base.config.model_copy(update={"ambient_temperature_c": v["ambient_temperature_c"]})
    text = set_elevation(ledger_text, "117", v["tower_117_elevation_m"])
    line = parse_ledger(set_elevation(text, "118", v["tower_118_elevation_m"]))
    return dataclasses.replace(
        base,
        config=config,
        line=line,
        robot=robot,
        front_motor=motor(base.front_motor),
        rear_motor=motor(base.rear_motor),
    )


def field_values(mission: Mission, ledger_text: str) -> dict[str, float]:
    """The :data:`FIELD_PARAMETERS` as a mission has them (the inverse of
    :func:`field_mission`; the two motors must agree)."""
    robot = mission.robot
    tau = mission.front_motor.thermal_time_constant_motor_s
    if mission.rear_motor.thermal_time_constant_motor_s != tau:
        raise ValueError("field_values: the front and rear motors' τ_s differ")
    return {
        "ambient_temperature_c": mission.config.ambient_temperature_c,
        "housing_ambient_thermal_resistance_factor": (
            robot.housing_ambient_thermal_resistance_factor
        ),
        "thermal_time_constant_motor_s": tau,
        "centre_of_mass_below_wire_m": robot.centre_of_mass_below_wire_m,
        "descent_speed_m_per_s": robot.descent_speed_m_per_s,
        "regen_conduction_resistance_ohm": robot.regen_converter.conduction_resistance_ohm,
        "brake_resistance_ohm": robot.brake_chopper.resistance_ohm,
        "tower_117_elevation_m": elevation_of(ledger_text, "117"),
        "tower_118_elevation_m": elevation_of(ledger_text, "118"),
    }


def _ledger_row(lines: list[str], tower_id: str) -> tuple[int, int]:
    header = next(i for i, line in enumerate(lines) if line and not line.startswith("#"))
    col = lines[header].split(",").index("attachment_elevation_m")
    for i in range(header + 1, len(lines)):
        if lines[i].split(",")[0].strip() == tower_id:
            return i, col
    raise KeyError(f"tower {tower_id!r} is not in the ledger")


def elevation_of(ledger_text: str, tower_id: str) -> float:
    """One tower's ``attachment_elevation_m`` in a ledger's CSV text [m]."""
    lines = ledger_text.splitlines()
    row, col = _ledger_row(lines, tower_id)
    return float(lines[row].split(",")[col])


def set_elevation(ledger_text: str, tower_id: str, elevation_m: float) -> str:
    """The ledger's CSV text with one tower's ``attachment_elevation_m`` replaced."""
    lines = ledger_text.splitlines()
    row, col = _ledger_row(lines, tower_id)
    cells = lines[row].split(",")
    cells[col] = f"{elevation_m:.3f}"
    lines[row] = ",".join(cells)
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class FieldFit:
    """The fit's outcome: the values and the model's readings there (the sensitivities at a
    point: benchmarks/paper_field.py, central differences)."""

    names: tuple[str, ...]
    values: dict[str, float]
    readings: dict[str, float]
    evaluations: int  # pairs of runs, the Jacobian's included
    success: bool
    message: str

    @property
    def worst_deviation_k(self) -> float:
        return max(abs(d) for d in deviations_c(self.readings).values())


#: weight of the prior rows pulling each parameter toward its reference (per its range):
#: weak against the numbers (1 K each), enough to choose one point of a flat valley
PRIOR_WEIGHT = 0.05


def fit_field(
    base: Mission,
    ledger_text: str,
    names: Sequence[str],
    start: dict[str, float] | None = None,
    step_s: float | None = None,
    max_evaluations: int = 80,
    target_k: float = 0.005,
    log: Callable[[str], None] | None = None,
) -> FieldFit:
    """Fit the named :data:`FIELD_PARAMETERS` to :data:`PUBLISHED` with scipy's least squares
    (trust-region reflective within each parameter's range, finite-difference Jacobian on 4 %
    of each range: the readings move in steps where the strategy switches, so the differences
    must span more than one switch). Residuals are model − paper in K; weak prior rows
    (:data:`PRIOR_WEIGHT` per range) pick a point where the numbers do not pin all of them.

    Each evaluation is two whole missions, so the fit stops after ``max_evaluations`` of them
    (the Jacobian's included) or once every number is within ``target_k`` [K], and returns the
    best point it evaluated (least squared deviations plus prior rows)."""
    params = [_BY_NAME[n] for n in names]
    span = np.array([p.high - p.low for p in params])
    ref = np.array([p.reference for p in params])
    x0 = np.array([(start or {}).get(p.name, p.reference) for p in params])
    cache: dict[tuple[float, ...], dict[str, float]] = {}
    best: dict[str, Any] = {"cost": math.inf, "worst_k": math.inf, "x": x0}

    def readings_at(x: np.ndarray) -> dict[str, float]:
        key = tuple(np.round(x, 9))
        if key not in cache:
            values = dict(zip(names, map(float, x), strict=True))
            runs = run_pair(field_mission(base, ledger_text, values), step_s)
            cache[key] = field_readings(runs["servo"], runs["paper"])
            if log is not None:
                dev = deviations_c(cache[key])
                log(
                    " ".join(f"{n}={v:.4g}" for n, v in values.items())
                    + " | "
                    + " ".join(f"{d:+.2f}" for d in dev.values())
                )
        return cache[key]

    def residuals(x: np.ndarray) -> np.ndarray:
        if len(cache) >= max_evaluations or best["worst_k"] <= target_k:
            raise _Done
        dev = np.array(list(deviations_c(readings_at(x)).values()))
        rows = np.concatenate([dev, PRIOR_WEIGHT * (x - ref) / span])
        cost = float(np.sum(rows**2))
        if cost < best["cost"]:
            best.update(cost=cost, worst_k=float(np.max(np.abs(dev))), x=x.copy())
        return rows

    lo = np.array([p.low for p in params])
    hi = np.array([p.high for p in params])
    try:
        result = least_squares(
            residuals,
            np.clip(x0, lo, hi),
            bounds=(lo, hi),
            method="trf",
            x_scale=span,
            diff_step=0.04 * span / np.maximum(np.abs(x0), 1e-9),
        )
        message, success = str(result.message), bool(result.success)
    except _Done:
        within = best["worst_k"] <= target_k
        message = f"every number within {target_k} K" if within else "evaluation budget spent"
        success = within
    x_best = np.asarray(best["x"])
    values = dict(zip(names, map(float, x_best), strict=True))
    return FieldFit(
        names=tuple(names),
        values=values,
        readings=readings_at(x_best),
        evaluations=len(cache),
        success=success,
        message=message,
    )


class _Done(Exception):
    """The fit's budget is spent or its target met (raised through least_squares)."""
