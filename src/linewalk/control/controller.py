"""The mission controller: mode switching, speed reference, safety and a braking policy.

It runs unchanged against the simulated plant and against a hardware layer: its only inputs
are :class:`Measurement` and :class:`WindingEstimate`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

from linewalk.control.braking import (
    BRAKE_ENTER_MARGIN_N,
    BRAKE_EXIT_MARGIN_N,
    BrakingModel,
    previewed,
)
from linewalk.control.safety.stop_and_cool import SafetyState, SafetySupervisor
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.line.section import LineSection
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION, SafetyLimits
from linewalk.core.vocabulary import Binding

#: a start from standstill on a descent runs in servo mode up to this fraction of the
#: reference speed, then unpowered braking takes over
SERVO_START_FRACTION = 0.95
#: gain of the braking disturbance observer per control step (0: off, 1: the last step's
#: estimate as it is)
DISTURBANCE_GAIN = 0.3
#: a step whose end slope differs more than this from the one braked for is not used [rad]
DISTURBANCE_SLOPE_STEP_RAD = math.radians(0.5)


class BrakingPolicy(Protocol):
    name: str

    def front_target_a(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]: ...

    def reset(self) -> None: ...


class StrategyController(Protocol):
    """A strategy's own controller, which the supervisor is put above
    (:class:`linewalk.control.safety.supervised.Supervised`): the step interface, its control
    period and its stop-and-cool rule."""

    @property
    def period_s(self) -> float: ...

    @property
    def name(self) -> str: ...

    @property
    def safety(self) -> SafetySupervisor: ...

    @property
    def safety_state(self) -> SafetyState: ...

    def step(self, t_s: float, m: Measurement, est: WindingEstimate) -> Command: ...


class MissionController:
    """``step(t, measurement, estimate) -> Command``; ``policy=None`` means servo everywhere."""

    def __init__(
        self,
        name: str,
        drivetrain: Drivetrain,
        ambient_c: float,
        policy: BrakingPolicy | None,
        limits: SafetyLimits,
        control_period_s: float,
        *,
        preview_line: LineSection | None = None,
        servo_share: Callable[[Measurement, float], tuple[float, str]] | None = None,
        descent_speed: Callable[[Measurement, float], float] | None = None,
        early_resume: Callable[[Measurement, WindingEstimate], str] | None = None,
    ):
        """``preview_line``: the ledger for a slope preview (brake for the slope at the end of
        the coming step when it is steeper: at a tower the wire's slope changes abruptly);
        ``servo_share``: a split of the driving torque in servo mode, (measurement, speed
        setpoint) → (front share of the wheel force, binding), None keeping the amplifiers'
        own; ``descent_speed``: a choice of the descent speed, (measurement, the robot's descent
        speed) → the reference on a descent [m/s], None keeping the robot's; ``early_resume``:
        the stop-and-cool rule's early release (:class:`SafetySupervisor`)."""
        self.name = name
        self.model = BrakingModel(drivetrain, ambient_c)
        self.policy = policy
        self.period_s = control_period_s
        self.safety = SafetySupervisor(
            limits, drivetrain.robot.clamp.max_engage_speed_m_per_s, early_resume=early_resume
        )
        self._braking = False
        self._starting = False  # bringing the robot up to speed in servo mode (see step)
        self._disturbance = 0.0  # braking force the model misses, estimated [N] (see step)
        self._last_brake: tuple[float, float, float, float] | None = None  # v, slope, I_1, u
        self.servo_share = servo_share
        self.descent_speed = descent_speed
        self.preview_line = preview_line

    def previewed(self, m: Measurement) -> Measurement:
        """``m`` with the slope the coming step will see (:func:`previewed`)."""
        return m if self.preview_line is None else previewed(m, self.preview_line, self.period_s)

    @property
    def safety_state(self) -> SafetyState:
        return self.safety.state

    def powered_braking_split(self, m: Measurement, speed_m_per_s: float) -> tuple[float, str]:
        """The front share of the servo force when the supervisor brakes with the amplifiers:
        the strategy's servo split if it has one (NaN: the amplifiers' own)."""
        if self.servo_share is None:
            return math.nan, ""
        return self.servo_share(m, speed_m_per_s)

    def applied(self, command: Command) -> None:
        """The supervisor replaced this controller's command with ``command``: what the
        disturbance observer learns from the coming step is not about its own braking."""
        if command.mode is not Mode.BRAKE:
            self._last_brake = None
        else:
            v, slope, _, _ = self._last_brake or (0.0, 0.0, 0.0, 0.0)
            self._last_brake = (v, slope, command.front_current_a, command.rear_duty)

    def _disturbance_n(self, m: Measurement, est: WindingEstimate) -> float:
        """The braking force the model missed over the last step, filtered [N] (> 0: the robot
        gained more speed than the model said). The allocation works from the controller's
        model: a winding estimate that is too low makes the rear look stronger than it is, and
        the proportional speed correction alone would leave the robot running above its
        reference. Comparing the measured change of speed with the one the model expected for
        the last command estimates that error (a disturbance observer); it is added to the
        demand. Reset whenever the last step was not unpowered braking."""
        last = self._last_brake
        self._last_brake = None
        if last is None or m.clamped:
            self._disturbance = 0.0
            return 0.0
        v_prev, slope, front_a, duty = last
        if abs(m.slope_angle_rad - slope) > DISTURBANCE_SLOPE_STEP_RAD:
            return self._disturbance  # a tower in the step: its slope is not the model's
        v_mid = 0.5 * (v_prev + m.speed_m_per_s)
        braking = self.model.braking_force_n(front_a, duty, v_mid, est.winding_rear_c)
        mass = self.model.dt.effective_mass_kg
        expected = (-self.model.required_force_n(slope, v_mid) - braking) / mass
        measured = (m.speed_m_per_s - v_prev) / self.period_s
        missed = mass * (measured - expected)
        if math.isfinite(missed):
            self._disturbance += DISTURBANCE_GAIN * (missed - self._disturbance)
        return self._disturbance

    def step(self, t_s: float, m: Measurement, est: WindingEstimate) -> Command:
        state = self.safety.update(m, est)
        m = self.previewed(m)
        braked_last = self._last_brake
        self._last_brake = None  # set again below if this step brakes
        if state is SafetyState.STOPPING or state is SafetyState.HOLDING:
            return self._thermal_stop(m, state)
        slope = m.slope_angle_rad
        reference = self.model.reference_speed_m_per_s(slope)
        if self.descent_speed is not None and slope < 0.0:
            reference = self.descent_speed(m, reference)
        if self.policy is None:
            return Command(Mode.SERVO, speed_setpoint_m_per_s=reference)
        demand = self.model.braking_demand_n(slope, m.speed_m_per_s, reference)
        start = self._servo_start(m, reference, self.policy)
        if start is not None:
            return start
        if not self._braking:
            if self.servo_share is None:
                return Command(Mode.SERVO, speed_setpoint_m_per_s=reference)
            share, why = self.servo_share(m, reference)
            return Command(
                Mode.SERVO, speed_setpoint_m_per_s=reference, servo_front_share=share, binding=why
            )
        self._last_brake = braked_last
        demand += self._disturbance_n(m, est)
        target, reason = self.policy.front_target_a(t_s, self.period_s, m, est, self.model, demand)
        # Below the reference (e.g. starting from rest) the channels are sized for the speed
        # the robot is about to reach: at standstill the EMF is zero and a duty computed for it
        # would let the robot roll free for a whole control period.
        speed = max(m.speed_m_per_s, reference)
        alloc = self.model.allocate(demand, target, speed, est.winding_front_c, est.winding_rear_c)
        binding = alloc.binding or reason
        if binding == Binding.CAPACITY_SHORTFALL and m.speed_m_per_s <= reference:
            binding = (
                Binding.ACCELERATING
            )  # below the reference speed a shortfall is no problem yet
        self._last_brake = (
            m.speed_m_per_s,
            m.slope_angle_rad,
            alloc.front_current_a,
            alloc.rear_duty,
        )
        return alloc.command(binding)

    def _thermal_stop(self, m: Measurement, state: SafetyState) -> Command:
        """Stop-and-cool: slow to the clamp's speed with the servo amplifiers, then hold."""
        if state is SafetyState.HOLDING:
            return Command(Mode.HOLD, binding=Binding.THERMAL_STOP)
        self._braking = False
        if (
            m.clamped
            or abs(m.speed_m_per_s) <= CLAMP_SPEED_FRACTION * self.safety.clamp_speed_m_per_s
        ):
            return Command(Mode.HOLD, binding=Binding.THERMAL_STOP)
        return Command(Mode.SERVO, speed_setpoint_m_per_s=0.0, binding=Binding.THERMAL_STOP)

    def _servo_start(
        self, m: Measurement, reference: float, policy: BrakingPolicy
    ) -> Command | None:
        """Enter or leave braking by the slope's need (with a margin each way); while braking
        below the reference speed (a start from standstill, the end of a stop, a climb's top)
        the servo amplifiers bring the robot up to it: unpowered braking has little back-EMF to
        act with there, and on a steep slope the robot would gain far more than the reference
        within a control period. The servo start's command, or None."""
        need = -self.model.required_force_n(m.slope_angle_rad, reference)
        friction = self.model.friction_force_n()
        slow = m.clamped or m.speed_m_per_s < SERVO_START_FRACTION * reference
        if self._braking and need < friction + BRAKE_EXIT_MARGIN_N:
            self._braking = False
        elif not self._braking and need > friction + BRAKE_ENTER_MARGIN_N:
            self._braking = True
            self._starting = slow
            policy.reset()
        if self._braking and slow:
            self._starting = (
                self._starting or m.clamped or m.speed_m_per_s <= self.safety.clamp_speed_m_per_s
            )
            if self._starting:
                return Command(
                    Mode.SERVO, speed_setpoint_m_per_s=reference, binding=Binding.SERVO_START
                )
        self._starting = False
        return None
