"""The rear channel's brake resistor R_Z as one lumped thermal node, as pure functions (SI, °C).

    C_Z·dT/dt = P − (T − T_A)/R_th,Z,        P = R_Z(T)·I_rms²,
    R_Z(T) = R_25·(1 + α·(T − 25 °C)).

The heat P is what the chopper dissipates in R_Z (the plant's ``power_brake_resistor_w``: the
RMS current of the series-switch waveform squared times R_Z, :mod:`linewalk.core.models.channels`).
One node stands for the element and its aluminium housing (they are coupled closely: the element
is moulded into the housing), one resistance for the housing to the air around it (or to the
plate it is screwed to), one capacity for the part. With P held over a step (or I_rms² held and
R_Z(T) affine in T) the node is linear over the step and :func:`step` solves it exactly:

    T(h) = T_∞ + (T_0 − T_∞)·e^{a·h},  a = (α·R_25'·I² − 1/R_th)/C,  T_∞ = −b/a,

with R_25' = R_25 and b = (R_25·(1 − 25 α)·I² + P_0 + T_A/R_th)/C (P_0: a held extra heat).
The steady state of a held power is T_A + P·R_th.

The preset's figures (``[brake_chopper]`` of robot-default.toml, docs/models.md) are those of a
50 W aluminium-housed wirewound resistor (TE Connectivity HSA50 / Arcol HS50 style).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from linewalk.core.params.records import BrakeChopperParams

#: the temperature a resistor's nominal value and its TCR refer to [°C]
REFERENCE_TEMPERATURE_C = 25.0


@dataclass(frozen=True, slots=True)
class ResistorNode:
    """The lumped node's coefficients [SI, °C]."""

    resistance_ref_ohm: float  # R_25
    temperature_coefficient_per_k: float  # α (TCR)
    thermal_resistance_k_per_w: float  # R_th,Z: the part to the air (as mounted)
    heat_capacity_j_per_k: float  # C_Z

    @property
    def time_constant_s(self) -> float:
        """R_th,Z·C_Z [s] (at zero current)."""
        return self.thermal_resistance_k_per_w * self.heat_capacity_j_per_k


def resistance_ohm(node: ResistorNode, temperature_c: float) -> float:
    """R_Z(T) = R_25·(1 + α·(T − 25 °C)) [Ω]."""
    return node.resistance_ref_ohm * (
        1.0 + node.temperature_coefficient_per_k * (temperature_c - REFERENCE_TEMPERATURE_C)
    )


def steady_state_for_power_c(node: ResistorNode, power_w: float, ambient_c: float) -> float:
    """Steady temperature for a held heat input: T_A + P·R_th,Z [°C]."""
    return ambient_c + power_w * node.thermal_resistance_k_per_w


def steady_state_c(node: ResistorNode, current_rms_sq_a2: float, ambient_c: float) -> float:
    """Steady temperature for a held I_rms² with R_Z(T) [°C] (math.inf: no steady state,
    α·R_25·R_th·I² ≥ 1)."""
    r_th = node.thermal_resistance_k_per_w
    denominator = 1.0 - r_th * node.temperature_coefficient_per_k * node.resistance_ref_ohm * (
        current_rms_sq_a2
    )
    if denominator <= 0.0:
        return math.inf
    return ambient_c + r_th * resistance_ohm(node, ambient_c) * current_rms_sq_a2 / denominator


def held_power_step_c(
    temperature_c: float,
    power_w: float,
    ambient_c: float,
    thermal_resistance_k_per_w: float,
    heat_capacity_j_per_k: float,
    dt_s: float,
) -> float:
    """Temperature [°C] after dt_s with the heat input ``power_w`` [W] held (exact): plain
    floats (the batch kernel's copy of the plant calls this one)."""
    equilibrium_c = ambient_c + power_w * thermal_resistance_k_per_w
    decay = math.exp(-dt_s / (thermal_resistance_k_per_w * heat_capacity_j_per_k))
    return equilibrium_c + (temperature_c - equilibrium_c) * decay


def step_power_c(
    node: ResistorNode, temperature_c: float, power_w: float, ambient_c: float, dt_s: float
) -> float:
    """Temperature [°C] after dt_s with the heat input ``power_w`` [W] held (exact)."""
    return held_power_step_c(
        temperature_c,
        power_w,
        ambient_c,
        node.thermal_resistance_k_per_w,
        node.heat_capacity_j_per_k,
        dt_s,
    )


def step(
    node: ResistorNode,
    temperature_c: float,
    current_rms_sq_a2: float,
    ambient_c: float,
    dt_s: float,
) -> float:
    """Temperature [°C] after dt_s with I_rms² held and the heat R_Z(T(t))·I_rms² (exact for
    the affine R_Z(T); where no steady state exists the temperature grows without bound)."""
    c = node.heat_capacity_j_per_k
    r_th = node.thermal_resistance_k_per_w
    alpha, r25 = node.temperature_coefficient_per_k, node.resistance_ref_ohm
    rate = (alpha * r25 * current_rms_sq_a2 - 1.0 / r_th) / c
    forcing = (
        r25 * (1.0 - alpha * REFERENCE_TEMPERATURE_C) * current_rms_sq_a2 + ambient_c / r_th
    ) / c
    if abs(rate * dt_s) < 1e-12:  # T' = forcing + rate·T with rate ≈ 0: a straight line
        return temperature_c + (forcing + rate * temperature_c) * dt_s
    equilibrium_c = -forcing / rate
    return equilibrium_c + (temperature_c - equilibrium_c) * math.exp(rate * dt_s)


def node_of(chopper: BrakeChopperParams) -> ResistorNode:
    """The node of a robot's ``[brake_chopper]``."""
    return ResistorNode(
        chopper.resistance_ohm,
        chopper.resistor_temperature_coefficient_per_k,
        chopper.resistor_thermal_resistance_k_per_w,
        chopper.resistor_heat_capacity_j_per_k,
    )
