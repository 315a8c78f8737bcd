"""Where the allocator's plans start: the mission estimator's winding and housing temperatures
(the observer for strategy ``optimal``), the measured ambient, and the front current the
battery accepts at the measured state of charge.

The allocator keeps no thermal model of its own (issue 11): every plan starts from the state
the step's estimator handed the controller, so the observer, the supervisor's rules and the
plans see one estimate."""

from __future__ import annotations

import math

from linewalk.control.braking import BrakingModel
from linewalk.drivetrain import Drivetrain
from linewalk.interface import Measurement, WindingEstimate
from linewalk.models.battery import charge_acceptance_power_w, open_circuit_voltage_v
from linewalk.models.channels import charge_limited_current_a


class PlanState:
    """``state`` = (T_w1, T_s1, T_w2, T_s2) [°C] a plan starts from, the ambient it relaxes to
    [°C] and the battery's charge-acceptance limit on the front current ``charge_limit_a`` [A]."""

    def __init__(self, drivetrain: Drivetrain, model: BrakingModel, ambient_c: float) -> None:
        self.dt = drivetrain
        self.model = model
        self.ambient_c = ambient_c
        self.state = [ambient_c, ambient_c, ambient_c, ambient_c]
        self.charge_limit_a = math.inf

    def update(self, m: Measurement, est: WindingEstimate) -> None:
        """Take the estimate of this step (a non-finite one keeps the last state: the
        estimator's own fault handling decides, the plans do not start from NaN) and the
        measured ambient; recompute the charge-acceptance limit."""
        seen = [est.winding_front_c, est.housing_front_c, est.winding_rear_c, est.housing_rear_c]
        if all(math.isfinite(v) for v in seen):
            self.state = seen
        if math.isfinite(m.ambient_temperature_c):
            self.ambient_c = m.ambient_temperature_c
        self.charge_limit_a = self._charge_limit_a(m)

    def _charge_limit_a(self, m: Measurement) -> float:
        """The front current whose recovered power the battery accepts at its maximum charge
        current (with the auxiliary load) [A]; 0 when full, inf when the EMF cannot reach it."""
        b = self.dt.robot.battery
        if m.state_of_charge >= b.max_state_of_charge:
            return 0.0
        ocv = open_circuit_voltage_v(
            m.state_of_charge, b.cells_in_series, b.cell_voltage_empty_v, b.cell_voltage_full_v
        )
        p_max = charge_acceptance_power_w(
            ocv, b.max_charge_current_a, b.internal_resistance_ohm, self.dt.robot.auxiliary_power_w
        )
        conv = self.dt.robot.regen_converter
        return charge_limited_current_a(
            self.model.emf_v(m.speed_m_per_s),
            self.dt.front.resistance_ohm(self.state[0]),
            conv.forward_voltage_v,
            conv.conduction_resistance_ohm,
            conv.efficiency,
            p_max,
        )
