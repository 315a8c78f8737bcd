"""The supervisor above every strategy: speed envelope, no-progress watchdog, battery reserve.

Every command a strategy makes passes through :meth:`Supervisor.guard` before it reaches the
actuators (:class:`Supervised` wraps the strategy's controller; the simulator and the robot
runtime step only that wrapper). The stop-and-cool rule on the winding and flange
temperatures stays where it was (:mod:`linewalk.control.safety.stop_and_cool`, run by the mission
controller); the supervisor adds what no strategy may override:

**Speed envelope.** The route's :class:`~linewalk.control.safety.envelope.EnvelopeMap` says, segment by
segment, which means holds the reference speed, whether unpowered braking does with the
windings at a given temperature: the supervisor asks it at its bound on the windings (the
hotter estimate plus ``winding_bound_margin_k`` and the preview's adiabatic heating, never
below the flanges' readings, held while a stretch needing powered braking at the limit is in
the preview; the limit without an estimate). Looking ``preview_s`` ahead at the current
speed, the supervisor escalates in this order (each step an event with place and reason; the
simulator adds its cost in energy and heat):

1. ``above_rating`` — the unpowered channels beyond their continuous rating: where the
   strategy's command cannot meet its demand within the rating, its front current is kept and
   the allocation redone with the derated rated-current caps lifted (the winding and encoder
   temperatures, which the stop-and-cool rule guards, are the limits);
2. ``powered_braking`` — servo mode at the reference speed: the four-quadrant amplifiers brake
   at any speed, paid from the battery (the plant books it in the energy audit), split between
   the motors by the strategy where it has a split law (``powered_braking_split``). The same
   happens, unplanned, when the measured speed runs more than ``speed_tolerance`` above the
   reference and is not falling (model error, a full battery that refuses regeneration);
3. ``cannot_proceed`` — before a stretch that no means holds (a descent beyond the amplifiers
   or the wheels' adhesion, a climb beyond the drives) the robot brakes to standstill
   ``stop_margin_m`` before it, engages the clamp and stays there.

**No waiting out the battery.** ``cannot_proceed`` also ends a run that makes no progress:
after ``stall_timeout_s`` of running (thermal stops not counted) without advancing
``progress_m``, or at a thermal stop less than ``stop_progress_m`` beyond the previous one when
that one cooled the motors fully (the stretch is beyond the robot at its thermal limits). So a
stretch it cannot pass costs at most one full cool-down plus ``stall_timeout_s``.

**Battery reserve.** The robot keeps the energy to drive back to the span's first tower
(``battery_reserve_factor`` times the map's estimate) plus ``battery_reserve_hold_s`` of its
auxiliaries; when the battery's remaining energy above its minimum charge falls to that, it
stops, clamps and raises ``battery_reserve``.

**Hardware fault.** On the robot, a measurement that fails its plausibility check (a NaN,
text or absurd wheel-encoder speed, an odometry jump; :mod:`linewalk.edge.runtime.plausibility`) is
handed to :meth:`Supervisor.hardware_fault`: a ``hardware_fault`` event naming it, and a halt
like the others. While the speed sensor is not trusted the halt cannot wait for the measured
speed to fall: it brakes blind in servo mode (setpoint 0) for ``BLIND_STOP_FACTOR`` times the
servo response's time from the last good speed down to the clamp's engage threshold (at once if
it was below), then engages the clamp.

The halts are final: the clamp holds and the supervisor says so every step until a person
decides (on the robot: the ground station).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from linewalk.control.braking import BrakingModel, previewed
from linewalk.control.safety.envelope import MEANS_NAMES, EnvelopeMap, Means
from linewalk.control.safety.resistor_guard import ResistorGuard
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervisor_records import (
    BLIND_STOP_FACTOR,
    SHORT_BINDINGS,
    Halt,
    Watch,
    braking_short,
    escalation_detail,
    halt_binding,
    preview_end_m,
    preview_heating_k,
    preview_worst,
    stretch_reason,
    winding_bound_c,
)
from linewalk.core.interface import (
    MAX_PENDING_EVENTS,
    Command,
    ControlEvent,
    EventKind,
    Measurement,
    Mode,
    WindingEstimate,
)
from linewalk.core.line.section import LineSection
from linewalk.core.models.battery import energy_between_j
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION, SupervisorParams
from linewalk.core.params.safety import NEAR_MAX_SPEED_FRACTION as NEAR_MAX_SPEED_FRACTION
from linewalk.core.params.safety import SPEED_SLACK_M_PER_S as SPEED_SLACK_M_PER_S
from linewalk.core.vocabulary import Binding


class Supervisor:
    """``guard(t, measurement, estimate, command, thermal_state) -> Command``."""

    def __init__(
        self,
        envelope: EnvelopeMap,
        model: BrakingModel,
        params: SupervisorParams,
        period_s: float,
        line: LineSection | None = None,
        resistor: ResistorGuard | None = None,
    ) -> None:
        self.envelope = envelope
        #: the brake resistor's guard (control/safety/resistor_guard.py; None: not guarded)
        self.resistor = resistor
        self.line = line  # the ledger, for the slope of the coming step (None: as measured)
        self.model = model
        self.unrated = BrakingModel(
            model.dt, model.ambient_c, model.speed_time_constant_s, continuous_rating=False
        )
        self.params = params
        self.period_s = period_s
        robot = model.dt.robot
        self.clamp_speed_m_per_s = robot.clamp.max_engage_speed_m_per_s
        self.max_speed_m_per_s = robot.max_speed_m_per_s
        self.halt: Halt | None = None
        self.halt_reason = ""
        #: the escalation in force now: a Means (NOMINAL when none) and whether it is unplanned
        self.escalation = Means.NOMINAL
        self.unplanned = False
        self._unplanned_until_s = -math.inf
        self.halting = False
        self._speed_prev = 0.0
        self._braking_steps = 0  # consecutive steps measured in unpowered braking
        self._watch = Watch()
        #: False once the speed sensor has failed (the measured speed is its last good value)
        self.speed_trusted = True
        self._blind_until_s = -math.inf  # the blind servo stop brakes until then
        #: the most the windings can heat over the preview (and a period) [K]
        top_speed = float(envelope.speed_m_per_s.max()) * (1.0 + params.speed_tolerance)
        self.preview_heating_k = preview_heating_k(
            model.dt, model.ambient_c, top_speed, params.preview_s + period_s
        )
        #: the bound on the windings now (NaN: none yet, the limit) and per segment the highest
        #: the guard picked its means with while the segment was in its preview
        self.winding_bound_c = math.nan
        self._bound_seen_c = [math.nan] * len(envelope.start_m)
        self._held_bound_c = math.nan
        # bounded: a loop that never asks for them cannot make the supervisor grow
        self._events: deque[ControlEvent] = deque(maxlen=MAX_PENDING_EVENTS)

    # ------------------------------------------------------------------ events
    def pop_events(self) -> list[ControlEvent]:
        """The events since the last call, oldest first."""
        out = list(self._events)
        self._events.clear()
        return out

    def _emit(self, kind: EventKind, m: Measurement, detail: str, **data: Any) -> None:
        self._events.append(ControlEvent(kind, m.time_s, m.position_m, detail, data))

    # ------------------------------------------------------------------ halts
    def _halt_command(self, m: Measurement, binding: str) -> Command:
        if not self.speed_trusted:  # the speed is unknown: a timed servo stop, then the clamp
            slowed = m.time_s >= self._blind_until_s - 1e-9
        else:
            slowed = abs(m.speed_m_per_s) <= CLAMP_SPEED_FRACTION * self.clamp_speed_m_per_s
        if m.clamped or slowed:
            return Command(Mode.HOLD, binding=binding)
        return Command(Mode.SERVO, speed_setpoint_m_per_s=0.0, binding=binding)

    def _set_halt(self, m: Measurement, halt: Halt, reason: str, **data: Any) -> Command:
        self.halt, self.halt_reason = halt, reason
        self._leave_escalation()
        self._emit(EventKind(halt.value), m, reason, **data)
        return self._halt_command(m, halt_binding(halt))

    def hardware_fault(self, m: Measurement, detail: str, speed_trusted: bool = True) -> None:
        """A sensor failed its plausibility check (``detail`` names it, its value and what was
        expected; ``m`` carries the last good values): a ``hardware_fault`` event, and the robot
        halts on the clamp (unless halted already). ``speed_trusted=False``: the measured speed
        is no longer the robot's, so the halt brakes blind for a bounded time before it clamps."""
        if not speed_trusted and self.speed_trusted:
            self.speed_trusted = False
            threshold = CLAMP_SPEED_FRACTION * self.clamp_speed_m_per_s
            v = abs(m.speed_m_per_s)
            tau = self.model.dt.robot.servo_amplifier.speed_time_constant_s
            blind = BLIND_STOP_FACTOR * tau * math.log(v / threshold) if v > threshold else 0.0
            self._blind_until_s = m.time_s + blind + (self.period_s if blind > 0.0 else 0.0)
        self._emit(EventKind.HARDWARE_FAULT, m, detail)
        if self.halt is None:
            self.halt, self.halt_reason = Halt.HARDWARE_FAULT, detail
            self._leave_escalation()

    def run_envelope(self) -> EnvelopeMap:
        """The envelope as this supervisor's run used it: each segment's means at the highest
        bound on the windings the guard looked at it with (the limit where it never did)."""
        return self.envelope.scheduled(np.array(self._bound_seen_c))

    def _note_bound(self, k: int, position_m: float, speed: float) -> None:
        """Record the bound now for the segments of the preview from segment ``k``."""
        env, bound = self.envelope, self.winding_bound_c
        end = preview_end_m(env, k, position_m, speed, self.params.preview_s)
        seen = self._bound_seen_c
        for i in range(k, env.index_at(max(end, position_m)) + 1):
            if math.isnan(bound):
                seen[i] = math.inf  # an unknown bound: the limit for good
            elif not seen[i] >= bound:  # NaN (not seen yet) or lower
                seen[i] = bound

    def _leave_escalation(self) -> None:
        self.escalation, self.unplanned = Means.NOMINAL, False

    def _battery_short(self, m: Measurement) -> tuple[bool, float, float]:
        b = self.model.dt.robot.battery
        left = energy_between_j(
            b.min_state_of_charge,
            m.state_of_charge,
            b.capacity_ah,
            b.cells_in_series,
            b.cell_voltage_empty_v,
            b.cell_voltage_full_v,
        )
        p = self.params
        need = (
            p.battery_reserve_factor * self.envelope.return_energy_at_j(m.position_m)
            + self.model.dt.robot.auxiliary_power_w * p.battery_reserve_hold_s
        )
        return left <= need, left, need

    def _watchdog(self, m: Measurement, command: Command, thermal: SafetyState) -> str:
        """Why the robot cannot proceed by its own progress ("" if it can)."""
        w = self._watch
        p = self.params
        pos = m.position_m
        why = ""
        if pos >= w.furthest_m + p.progress_m:
            w.furthest_m, w.running_s = pos, 0.0
        elif thermal is SafetyState.RUN and command.mode is not Mode.HOLD and not m.clamped:
            w.running_s += self.period_s
            if w.running_s >= p.stall_timeout_s:
                why = (
                    f"no progress: {w.running_s:.0f} s of running without "
                    f"{p.progress_m:g} m of progress"
                )
        if thermal is not SafetyState.RUN and w.thermal is SafetyState.RUN:  # a stop begins
            if (
                w.last_resume_full
                and math.isfinite(w.last_stop_m)
                and pos - w.last_stop_m < p.stop_progress_m
            ):
                why = (
                    f"at its thermal limits: a thermal stop {pos - w.last_stop_m:.1f} m after "
                    f"the previous one, which cooled the motors fully"
                )
            w.last_stop_m = pos
        w.thermal = thermal
        return why

    def note_resume(self, full_cool_down: bool) -> None:
        """The thermal supervisor ended a stop (by its hysteresis, or early)."""
        self._watch.last_resume_full = full_cool_down

    # ------------------------------------------------------------------ the guard
    def guard(
        self,
        t_s: float,
        m: Measurement,
        est: WindingEstimate,
        command: Command,
        thermal: SafetyState,
    ) -> Command:
        """The command that goes to the actuators this period."""
        if self.resistor is not None:
            self.resistor.observe(m, est, self._emit)
        out = self._guard(t_s, m, est, command, thermal)
        if self.resistor is not None:
            self.resistor.applied(out)
        self._speed_prev = max(m.speed_m_per_s, 0.0)
        self._braking_steps = self._braking_steps + 1 if out.mode is Mode.BRAKE else 0
        return out

    def _guard(
        self,
        t_s: float,
        m: Measurement,
        est: WindingEstimate,
        command: Command,
        thermal: SafetyState,
    ) -> Command:
        if self.halt is not None:
            return self._halt_command(m, halt_binding(self.halt))
        why = self._watchdog(m, command, thermal)
        if why:
            return self._set_halt(m, Halt.CANNOT_PROCEED, why)
        short, left, need = self._battery_short(m)
        if short:
            return self._set_halt(
                m,
                Halt.BATTERY_RESERVE,
                f"battery {left / 3600:.1f} Wh above its minimum charge, reserve {need / 3600:.1f} Wh"
                " (the way back to the span's first tower and the wait)",
                energy_left_j=left,
                reserve_j=need,
            )
        k = self.envelope.index_at(m.position_m)
        stop = self._stop_before_beyond(m, k)
        if stop is not None:
            return stop
        if thermal is not SafetyState.RUN or command.binding == Binding.THERMAL_STOP:
            self._leave_escalation()
            return command  # the thermal stop-and-cool: already braking to standstill
        out = self._escalate(t_s, m, est, command, k)
        if self.resistor is None:
            return out
        return self.resistor.apply(m, est, out, self.envelope.reference_at(k)[0])

    def _stop_before_beyond(self, m: Measurement, k: int) -> Command | None:
        """Before a stretch the robot cannot pass: brake to a halt in time (with the lead of
        a control period and the amplifiers' time constant) and hold there; on it already (a
        start there): hold, never release the clamp. None where no such stretch is near."""
        env = self.envelope
        pos, v = m.position_m, max(m.speed_m_per_s, 0.0)
        beyond = env.next_beyond(pos)
        if beyond is None:
            return None
        start_m = float(env.start_m[beyond])
        if beyond <= k:
            return self._set_halt(
                m, Halt.CANNOT_PROCEED, self._stretch_reason(beyond), stretch_start_m=start_m
            )
        stop_at = start_m - self.params.stop_margin_m
        decel = env.approach_deceleration_at(k)
        lead = v * (self.period_s + self.model.dt.robot.servo_amplifier.speed_time_constant_s)
        braking_distance = v * v / (2.0 * decel) if decel > 0.0 else math.inf
        if not (self.halting or stop_at - pos <= lead + braking_distance + 0.05):
            return None
        self.halting = True
        self._leave_escalation()
        if m.clamped or v <= CLAMP_SPEED_FRACTION * self.clamp_speed_m_per_s:
            return self._set_halt(
                m, Halt.CANNOT_PROCEED, self._stretch_reason(beyond), stretch_start_m=start_m
            )
        return self._halt_command(m, Binding.STOP_BEFORE)

    def _escalate(
        self, t_s: float, m: Measurement, est: WindingEstimate, command: Command, k: int
    ) -> Command:
        """The means the map asks for over the preview (or an unplanned need): powered braking
        with the servo amplifiers, unpowered braking beyond the rating, or the strategy's own
        command."""
        env, p = self.envelope, self.params
        v = max(m.speed_m_per_s, 0.0)
        ref_k, _ = env.reference_at(k)
        self.winding_bound_c = self._scheduled_bound(m, est, k, v)
        self._note_bound(k, m.position_m, v)
        bound = None if math.isnan(self.winding_bound_c) else self.winding_bound_c
        worst, j = preview_worst(env, k, m.position_m, v, p.preview_s, bound)
        reference = min(ref_k, env.reference_at(j)[0])
        level = Means.NOMINAL
        if worst >= Means.POWERED_BRAKING or self._unplanned_needed(t_s, m, command, k):
            level = Means.POWERED_BRAKING
        elif worst is Means.ABOVE_RATING:
            level = Means.ABOVE_RATING
        unplanned = level is Means.POWERED_BRAKING and worst < Means.POWERED_BRAKING
        if level is not self.escalation or unplanned != self.unplanned:
            self._enter(m, level, unplanned, j if not unplanned else k)
        if level is Means.POWERED_BRAKING:
            return Command(
                Mode.SERVO, speed_setpoint_m_per_s=reference, binding=Binding.POWERED_BRAKING
            )
        if (
            level is Means.ABOVE_RATING
            and command.mode is Mode.BRAKE
            and command.binding in SHORT_BINDINGS
        ):
            return self._above_rating(m, est, command, reference)
        return command

    def _scheduled_bound(self, m: Measurement, est: WindingEstimate, k: int, v: float) -> float:
        """The bound on the windings the guard picks its means with [°C] (NaN: the limit):
        :func:`winding_bound_c`, never falling while the preview holds a stretch that needs
        powered braking at the limit (the estimate moves with the current each means draws:
        without the hold the means would chatter at the stretch's threshold)."""
        p = self.params
        bound = winding_bound_c(est, m, p.winding_bound_margin_k, self.preview_heating_k)
        limit, _ = preview_worst(self.envelope, k, m.position_m, v, p.preview_s)
        held = self._held_bound_c if limit >= Means.POWERED_BRAKING else math.nan
        if held > bound:  # False where either is NaN
            bound = held
        self._held_bound_c = bound if limit >= Means.POWERED_BRAKING else math.nan
        return bound

    def _unplanned_needed(self, t_s: float, m: Measurement, command: Command, k: int) -> bool:
        """Powered braking the map did not plan: the robot runs above the reference speed (by
        more than the tolerance) and is not slowing down, or nears its maximum speed."""
        v = max(m.speed_m_per_s, 0.0)
        reference, braking = self.envelope.reference_at(k)
        p = self.params
        if self.unplanned:
            return t_s < self._unplanned_until_s or v > reference * (1.0 + 0.5 * p.speed_tolerance)
        if command.mode is not Mode.BRAKE or not braking:
            return False
        too_fast = braking_short(
            v, self._speed_prev, reference, p.speed_tolerance, self._braking_steps
        )
        if too_fast or v > NEAR_MAX_SPEED_FRACTION * self.max_speed_m_per_s:
            self._unplanned_until_s = t_s + p.unplanned_hold_s
            return True
        return False

    def _enter(self, m: Measurement, level: Means, unplanned: bool, k: int) -> None:
        self.escalation, self.unplanned = level, unplanned
        if level is Means.NOMINAL:
            return
        env = self.envelope
        bound = None if math.isnan(self.winding_bound_c) else self.winding_bound_c
        detail = escalation_detail(env, unplanned, m.speed_m_per_s, k, bound)
        # the bound on the windings the means was picked for (none: the limit)
        extra = {} if bound is None else {"winding_bound_c": bound}
        self._emit(
            EventKind(MEANS_NAMES[level]),
            m,
            detail,
            unplanned=unplanned,
            slope_deg=math.degrees(float(env.slope_angle_rad[k])),
            force_needed_n=float(env.need_n[k]),
            unpowered_capacity_n=float(env.unpowered_n[k]),
            servo_capacity_n=float(env.servo_n[k]),
            **extra,
        )

    def _stretch_reason(self, k: int) -> str:
        return stretch_reason(self.envelope, k)

    def _above_rating(
        self, m: Measurement, est: WindingEstimate, command: Command, reference: float
    ) -> Command:
        """The strategy's front current, the allocation redone without the rated-current caps."""
        model = self.unrated
        v = max(m.speed_m_per_s, 0.0)
        slope = (m if self.line is None else previewed(m, self.line, self.period_s)).slope_angle_rad
        demand = model.braking_demand_n(slope, v, reference)
        alloc = model.allocate(
            demand,
            command.front_current_a,
            max(v, reference),
            est.winding_front_c,
            est.winding_rear_c,
        )
        return alloc.command(Binding.ABOVE_RATING)
