"""Where the allocator's plans start: the mission estimator's winding and housing temperatures
(the observer for strategy ``optimal``), the measured ambient, and the front current the
battery accepts at the measured state of charge. With a forecast
(:class:`~linewalk.core.weather.forecast.PlanForecast`) the plans' ambient is the forecast's at
each point of the horizon, anchored to the measured ambient at plan time (:meth:`PlanState.ambient_at`).

The allocator keeps no thermal model of its own (issue 11): every plan starts from the state
the step's estimator handed the controller, so the observer, the supervisor's rules and the
plans see one estimate."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from linewalk.control.braking import BrakingModel
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.models.battery import charge_acceptance_power_w, open_circuit_voltage_v
from linewalk.core.models.channels import charge_limited_current_a

if TYPE_CHECKING:
    from linewalk.core.weather.forecast import PlanForecast


class PlanState:
    """``state`` = (T_w1, T_s1, T_w2, T_s2) [°C] a plan starts from, the ambient it relaxes to
    [°C] and the battery's charge-acceptance limit on the front current ``charge_limit_a`` [A].

    With ``forecast``: ``time_s`` [s] is the plan's time, ``offset_k`` [K] the measured minus
    the forecast air temperature then, and ``ambient_c`` the anchored forecast's (sol-air)
    ambient then."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        model: BrakingModel,
        ambient_c: float,
        forecast: PlanForecast | None = None,
    ) -> None:
        self.dt = drivetrain
        self.model = model
        self.ambient_c = ambient_c
        self.state = [ambient_c, ambient_c, ambient_c, ambient_c]
        self.charge_limit_a = math.inf
        #: σ of the estimated T_w1 − T_w2 [K] (both windings' σ, independent filters): the
        #: plans hold |ΔT̂| + k·σ_ΔT within the bound (search.bound_target_k)
        self.difference_std_k = 0.0
        self.forecast = forecast
        self.time_s = 0.0
        self.offset_k = 0.0
        self._ambients: tuple[tuple[float, float, int, float], list[float]] | None = None

    def update(self, m: Measurement, est: WindingEstimate) -> None:
        """Take the estimate of this step (a non-finite one keeps the last state: the
        estimator's own fault handling decides, the plans do not start from NaN) and the
        measured ambient; recompute the charge-acceptance limit."""
        seen = [est.winding_front_c, est.housing_front_c, est.winding_rear_c, est.housing_rear_c]
        if all(math.isfinite(v) for v in seen):
            self.state = seen
        self.difference_std_k = math.hypot(est.winding_std_front_k, est.winding_std_rear_k)
        fc = self.forecast
        if fc is None:
            if math.isfinite(m.ambient_temperature_c):
                self.ambient_c = m.ambient_temperature_c
        else:
            if math.isfinite(m.ambient_temperature_c):  # else the last anchor holds
                self.offset_k = fc.offset_k(m.time_s, m.ambient_temperature_c)
            self.time_s = m.time_s
            self.ambient_c = fc.ambient_c(m.time_s, self.offset_k)
        self.charge_limit_a = self._charge_limit_a(m)

    def ambient_at(self, time_s: float) -> float:
        """The ambient the plans' network relaxes to at mission time ``time_s`` [°C]: the
        anchored forecast's, or without one the ambient of now at every time."""
        if self.forecast is None:
            return self.ambient_c
        return self.forecast.ambient_c(time_s, self.offset_k)

    def ambients_along(
        self, durations_s: list[float], index: int, first_fraction: float, end: int
    ) -> list[float]:
        """The ambient [°C] of each route segment from ``index`` to ``end`` (``durations_s``:
        every segment's, the first one ``first_fraction`` of it), the segments travelled one
        after another from the plan's time (:meth:`PlanForecast.along`). Cached per plan
        start."""
        key = (self.time_s, self.offset_k, index, first_fraction)
        hit = self._ambients
        if hit is not None and hit[0] == key and len(hit[1]) >= end - index:
            return hit[1]
        assert self.forecast is not None  # the predictor asks only with a forecast
        out = self.forecast.along(
            durations_s[index:end], self.time_s, self.offset_k, first_fraction
        )
        self._ambients = (key, out)  # replaced whole: a snapshot's copy keeps its own
        return out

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
