"""The safety settings of a mission: the stop-and-cool limits (mission key ``[safety]``, used by
:mod:`linewalk.control.safety.stop_and_cool`) and the supervisor's settings (``[supervisor]``,
:mod:`linewalk.control.safety.supervisor`)."""

from __future__ import annotations

from pydantic import Field, model_validator

from linewalk.core.params.base import Record, check


class SafetyLimits(Record):
    """Thermal limits [°C] at which the robot stops, and below which it resumes."""

    flange_stop_c: float = Field(default=80.0, allow_inf_nan=False)
    flange_resume_c: float = Field(default=65.0, allow_inf_nan=False)
    winding_stop_c: float = Field(default=150.0, allow_inf_nan=False)
    winding_resume_c: float = Field(default=110.0, allow_inf_nan=False)
    winding_confidence_k: float = Field(default=2.0, ge=0.0, le=10.0, allow_inf_nan=False)
    """the winding limits hold on each estimate's upper confidence bound T̂_w + k·σ (issue 22
    item 3; σ the estimator's, 0 for one that states none) [-]"""

    @model_validator(mode="after")
    def _ordered(self) -> SafetyLimits:
        check(
            self.flange_resume_c < self.flange_stop_c,
            "flange_resume_c",
            self.flange_resume_c,
            f"below flange_stop_c = {self.flange_stop_c} °C",
        )
        check(
            self.winding_resume_c < self.winding_stop_c,
            "winding_resume_c",
            self.winding_resume_c,
            f"below winding_stop_c = {self.winding_stop_c} °C",
        )
        return self


class SupervisorParams(Record):
    """Settings of the supervisor (mission key ``[supervisor]``)."""

    speed_tolerance: float = Field(default=0.1, gt=0.0, le=0.5, allow_inf_nan=False)
    """how far above the reference speed (a fraction of it) the robot may run before its
    braking counts as short [-]"""
    servo_margin: float = Field(default=0.1, ge=0.0, lt=1.0, allow_inf_nan=False)
    """fraction of the servo amplifiers' force kept in reserve for model error: a stretch
    needing more is one the robot stops before [-]"""
    preview_s: float = Field(default=2.0, ge=0.0, allow_inf_nan=False)
    """escalation looks this far ahead at the current (or reference) speed [s]"""
    stop_margin_m: float = Field(default=2.0, ge=0.0, allow_inf_nan=False)
    """the robot halts this far before a stretch it cannot pass [m]"""
    stall_timeout_s: float = Field(default=60.0, gt=0.0, allow_inf_nan=False)
    """running this long without ``progress_m`` of progress ends in ``cannot_proceed`` [s]"""
    progress_m: float = Field(default=0.5, gt=0.0, allow_inf_nan=False)
    stop_progress_m: float = Field(default=5.0, ge=0.0, allow_inf_nan=False)
    """a thermal stop this close beyond the previous one (after a full cool-down) ends in
    ``cannot_proceed`` [m]"""
    unplanned_hold_s: float = Field(default=5.0, ge=0.0, allow_inf_nan=False)
    """an unplanned powered braking lasts at least this long [s]"""
    winding_bound_margin_k: float = Field(default=25.0, ge=0.0, allow_inf_nan=False)
    """the supervisor takes the windings at most this far above their estimate when it picks
    the means of braking by the envelope's temperature schedule (the estimators give no
    uncertainty; the paper's mapping is off by up to 21 K on the reference mission, README
    "Winding-temperature observer") [K]"""
    battery_reserve_factor: float = Field(default=1.25, ge=1.0, allow_inf_nan=False)
    battery_reserve_hold_s: float = Field(default=1800.0, ge=0.0, allow_inf_nan=False)
    """the reserve also keeps the auxiliaries running this long while the robot waits [s]"""
    # the brake resistor's guard (control/safety/resistor_guard.py): its estimate of R_Z's
    # temperature this close below the robot's resistor_max_temperature_c [K]
    brake_resistor_front_margin_k: float = Field(default=30.0, gt=0.0, allow_inf_nan=False)
    """... moves braking to the front (λ up) [K]"""
    brake_resistor_powered_margin_k: float = Field(default=15.0, gt=0.0, allow_inf_nan=False)
    """... brakes with the servo amplifiers instead of the chopper [K]"""
    brake_resistor_stop_margin_k: float = Field(default=5.0, ge=0.0, allow_inf_nan=False)
    """... stops and holds until it has cooled [K]"""

    @model_validator(mode="after")
    def _resistor_margins(self) -> SupervisorParams:
        check(
            self.brake_resistor_front_margin_k > self.brake_resistor_powered_margin_k,
            "brake_resistor_front_margin_k",
            self.brake_resistor_front_margin_k,
            "above brake_resistor_powered_margin_k = "
            f"{self.brake_resistor_powered_margin_k:g} K (the guard moves braking to the front"
            " before it brakes powered)",
        )
        check(
            self.brake_resistor_powered_margin_k > self.brake_resistor_stop_margin_k,
            "brake_resistor_powered_margin_k",
            self.brake_resistor_powered_margin_k,
            f"above brake_resistor_stop_margin_k = {self.brake_resistor_stop_margin_k:g} K (it"
            " brakes powered before it stops)",
        )
        return self


#: absolute slack on the speed tolerance [m/s] (sensor resolution at low speed)
#: below this fraction of the clamp's engage speed a stopping or halting robot engages the
#: clamp (the mission controller's stop, the supervisor's halt, the robot runtime's operator stop)
CLAMP_SPEED_FRACTION = 0.8
SPEED_SLACK_M_PER_S = 0.02


#: above this fraction of the robot's maximum speed the supervisor brakes powered, unplanned,
#: whatever the tolerance says (a mission whose working speeds run within their tolerance
#: band above it is refused: :func:`linewalk.core.mission.check_speed_thresholds`)
NEAR_MAX_SPEED_FRACTION = 0.95
