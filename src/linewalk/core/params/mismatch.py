"""A motor that is not its datasheet: the datasheet record with its thermal and electrical
values scaled (a robot's real motors, for the twin's plant apart from the controller's model,
issue 22). The names are the datasheet's symbols:

- ``R_th1``: winding-to-housing thermal resistance, ``R_th2``: housing-to-ambient;
- ``C_w``: the winding's heat capacity (τ_w = C_w·R_th1), ``C_s``: the housing's (τ_m = C_s·R_th2);
- ``I_0``: the no-load current, ``R_25``: the terminal resistance at the reference temperature.

Scaling a capacity keeps the other values: the time constant moves with the capacity and with
its resistance (τ_w' = τ_w·k_R_th1·k_C_w)."""

from __future__ import annotations

from collections.abc import Mapping

from linewalk.core.params.base import ParameterError, build, unknown_name
from linewalk.core.params.records import MotorParams

#: the parameters a motor may be scaled by, in the benchmark's order
MOTOR_FACTORS = ("R_th1", "R_th2", "C_w", "C_s", "I_0", "R_25")


def scaled_motor(motor: MotorParams, factors: Mapping[str, float], name: str = "") -> MotorParams:
    """``motor`` with each parameter of :data:`MOTOR_FACTORS` in ``factors`` multiplied by its
    factor (positive and finite; ParameterError naming the parameter otherwise), validated as
    a motor file is; ``name`` (default: the datasheet's with the factors) names the result."""
    for key, factor in factors.items():
        if key not in MOTOR_FACTORS:
            raise ParameterError(
                "invalid motor factors:\n  - " + unknown_name(key, key, MOTOR_FACTORS)
            )
        if not (isinstance(factor, int | float) and 0.0 < float(factor) < float("inf")):
            raise ParameterError(
                f"invalid motor factors:\n  - {key} = {factor!r}: expected a positive finite factor"
            )
    k = {key: float(factors.get(key, 1.0)) for key in MOTOR_FACTORS}
    data = motor.model_dump()
    data["thermal_resistance_winding_housing_k_per_w"] *= k["R_th1"]
    data["thermal_resistance_housing_ambient_k_per_w"] *= k["R_th2"]
    data["thermal_time_constant_winding_s"] *= k["R_th1"] * k["C_w"]
    data["thermal_time_constant_motor_s"] *= k["R_th2"] * k["C_s"]
    data["no_load_current_a"] *= k["I_0"]
    data["terminal_resistance_ohm"] *= k["R_25"]
    shown = ", ".join(f"{key}×{k[key]:.3g}" for key in MOTOR_FACTORS if k[key] != 1.0)
    data["name"] = name or (f"{motor.name} ({shown})" if shown else motor.name)
    data["estimates"] = list(data["estimates"])
    return build(MotorParams, data, f"{motor.name} scaled")
