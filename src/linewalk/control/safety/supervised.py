"""The supervised controller: a strategy's controller with the :class:`Supervisor` above it
(:mod:`linewalk.control.safety.supervisor`), the object the closed loops step."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervisor import Supervisor
from linewalk.core import event_details
from linewalk.core.interface import Command, Measurement, Mode, WindingEstimate
from linewalk.core.vocabulary import Binding


class Supervised:
    """A strategy's controller with the :class:`Supervisor` above it: the object the closed
    loops step. Everything else (``safety``, ``policy``, a strategy's own attributes) is the
    strategy controller's."""

    def __init__(self, inner: Any, supervisor: Supervisor) -> None:
        self.inner = inner
        self.supervisor = supervisor
        self._thermal_prev = SafetyState.RUN

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    @property
    def name(self) -> str:
        return str(self.inner.name)

    @property
    def period_s(self) -> float:
        return float(self.inner.period_s)

    @property
    def safety_state(self) -> SafetyState:
        return self.inner.safety_state

    def step(self, t_s: float, m: Measurement, est: WindingEstimate) -> Command:
        sup = self.supervisor
        if sup.halt is not None:
            return sup.guard(t_s, m, est, Command(Mode.HOLD), self.inner.safety_state)
        command = self.inner.step(t_s, m, est)
        thermal = self.inner.safety_state
        if thermal is SafetyState.RUN and self._thermal_prev is not SafetyState.RUN:
            sup.note_resume(self.inner.safety.resume_reason == event_details.COOLED)
        self._thermal_prev = thermal
        out = sup.guard(t_s, m, est, command, thermal)
        split = getattr(self.inner, "powered_braking_split", None)
        if out.binding == Binding.POWERED_BRAKING and split is not None:
            # the strategy may split the servo amplifiers' braking force between the motors
            # (within adhesion and their current, as on its climbs)
            share, _ = split(m, out.speed_setpoint_m_per_s)
            out = replace(out, servo_front_share=share)
        if out is not command:
            applied = getattr(self.inner, "applied", None)
            if applied is not None:
                applied(out)
        return out
