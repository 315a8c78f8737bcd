"""Battery pack: open-circuit voltage, internal resistance R_s and state of charge."""

from __future__ import annotations

from linewalk.core.units import SECONDS_PER_HOUR


def open_circuit_voltage_v(
    state_of_charge: float,
    cells_in_series: int,
    cell_voltage_empty_v: float,
    cell_voltage_full_v: float,
) -> float:
    """Pack OCV, linear in SOC between the empty and full cell voltages [V].

    A linear curve is a simplification of a Li-ion OCV curve; it is accurate to a few percent
    between 10 % and 90 % SOC, which is all the energy audit and the converter limits need."""
    soc = min(max(state_of_charge, 0.0), 1.0)
    return cells_in_series * (
        cell_voltage_empty_v + soc * (cell_voltage_full_v - cell_voltage_empty_v)
    )


def state_of_charge_after(
    state_of_charge: float, charge_current_a: float, dt_s: float, capacity_ah: float
) -> float:
    """SOC after dt_s at a constant current (> 0 charging) (coulomb counting)."""
    return state_of_charge + charge_current_a * dt_s / (capacity_ah * SECONDS_PER_HOUR)


def energy_between_j(
    state_of_charge_low: float,
    state_of_charge_high: float,
    capacity_ah: float,
    cells_in_series: int,
    cell_voltage_empty_v: float,
    cell_voltage_full_v: float,
) -> float:
    """Chemical energy between two states of charge, ∫V_oc dQ [J] (the linear OCV above):
    Q·n·(V_e·Δs + (V_f − V_e)·(s_high² − s_low²)/2)."""
    lo = min(max(state_of_charge_low, 0.0), 1.0)
    hi = min(max(state_of_charge_high, 0.0), 1.0)
    charge_c = capacity_ah * SECONDS_PER_HOUR
    return (
        charge_c
        * cells_in_series
        * (
            cell_voltage_empty_v * (hi - lo)
            + 0.5 * (cell_voltage_full_v - cell_voltage_empty_v) * (hi * hi - lo * lo)
        )
    )


def charge_acceptance_power_w(
    open_circuit_v: float,
    max_charge_current_a: float,
    internal_resistance_ohm: float,
    auxiliary_power_w: float,
) -> float:
    """Most power the battery bus takes [W]: the pack at its charge-current limit,
    V_oc·I_max + R_s·I_max², plus what the auxiliaries consume first."""
    p_max = (
        open_circuit_v * max_charge_current_a + internal_resistance_ohm * max_charge_current_a**2
    )
    return p_max + auxiliary_power_w
