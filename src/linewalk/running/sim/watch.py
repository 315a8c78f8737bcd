"""What the simulator sees that the controller cannot: events from the plant's truth on their
rising edge, and the cost of each escalation the supervisor books on its event."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

from linewalk.control.safety.envelope import EnvelopeMap, Means
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervised import Supervised
from linewalk.control.safety.supervisor_records import braking_short
from linewalk.core import event_details as details
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Measurement, Mode
from linewalk.core.vocabulary import EventKind
from linewalk.running.plant.simulated import EnergyFlows, SimulatedPlant
from linewalk.running.sim.result import Event

#: the supervisor's escalations whose cost the simulator books on their events
ESCALATIONS = (EventKind.ABOVE_RATING, EventKind.POWERED_BRAKING)


class EventLog:
    """Turns per-step conditions into events on their rising edge."""

    def __init__(self, span_names: list[str]) -> None:
        self.events: list[Event] = []
        self._active: dict[str, bool] = {}
        self._spans = span_names

    def emit(
        self,
        kind: EventKind,
        t: float,
        pos: float,
        span: int,
        detail: str = "",
        data: dict[str, Any] | None = None,
    ) -> int:
        """Append an event; its index in ``events``."""
        self.events.append(Event(kind, t, pos, self._spans[span], detail, data or {}))
        return len(self.events) - 1

    def edge(
        self,
        key: str,
        kind: EventKind,
        active: bool,
        t: float,
        pos: float,
        span: int,
        detail: Callable[[], str] | None = None,
    ) -> None:
        """Emit on the rising edge of ``active``; ``detail`` is formatted only then."""
        if active and not self._active.get(key, False):
            self.emit(kind, t, pos, span, detail() if detail is not None else "")
        self._active[key] = active


@dataclass(slots=True)
class Episode:
    """An escalation in force: its event and what it has cost so far (true energy flows)."""

    index: int | None = None
    start_s: float = 0.0
    battery_j: float = 0.0  # chemical energy drawn less stored, less what the auxiliaries took
    copper_j: float = 0.0
    resistor_j: float = 0.0

    def open(self, index: int, t_s: float) -> None:
        self.index, self.start_s = index, t_s
        self.battery_j = self.copper_j = self.resistor_j = 0.0

    def add(self, flows: EnergyFlows) -> None:
        if self.index is not None:
            self.battery_j += (
                flows.battery_discharged_j - flows.battery_stored_j - flows.auxiliary_j
            )
            self.copper_j += flows.copper_loss_front_j + flows.copper_loss_rear_j
            self.resistor_j += flows.brake_resistor_j

    def close(self, log: EventLog, t_s: float, position_m: float) -> None:
        if self.index is None:
            return
        ev = log.events[self.index]
        log.events[self.index] = replace(
            ev,
            data={
                **ev.data,
                "end_position_m": position_m,
                "duration_s": t_s - self.start_s,
                "battery_energy_j": self.battery_j,
                "copper_heat_j": self.copper_j,
                "brake_resistor_heat_j": self.resistor_j,
            },
        )
        self.index = None


def book_supervisor_events(
    log: EventLog,
    episode: Episode,
    controller: Supervised,
    t_s: float,
    position_m: float,
    span: int,
) -> None:
    """The supervisor's events for the coming step (decided at ``t_s``, where the robot is at
    ``position_m`` in ``span``); an escalation opens an episode, the return to nominal closes it."""
    sup = controller.supervisor
    own = getattr(controller.inner, "pop_events", None)  # a strategy's own (planner_fallback)
    for ev in [*sup.pop_events(), *(own() if own is not None else ())]:
        index = log.emit(ev.kind, ev.time_s, ev.position_m, span, ev.detail, ev.data)
        if ev.kind in ESCALATIONS:
            episode.close(log, t_s, position_m)
            episode.open(index, t_s)
    if episode.index is not None and sup.escalation is Means.NOMINAL:
        episode.close(log, t_s, position_m)


class TruthWatch:
    """The rising-edge events of one run from the plant's true state after each step."""

    def __init__(
        self,
        log: EventLog,
        drivetrain: Drivetrain,
        envelope: EnvelopeMap,
        speed_tolerance: float,
        step_s: float,
    ) -> None:
        # Runaway is about a sustained current: compare the mean square current, averaged over
        # the winding's own (coupled, fast) time constant, with the runaway current squared.
        from linewalk.core.models.thermal import time_constants_s

        self.log = log
        self.drivetrain = drivetrain
        self.envelope = envelope
        self.tolerance = speed_tolerance
        self.runaway_a = {
            "front": drivetrain.front.thermal.runaway_current_a(),
            "rear": drivetrain.rear.thermal.runaway_current_a(),
        }
        self.ms_window = math.exp(-step_s / time_constants_s(drivetrain.front.thermal)[0])
        self.mean_square = {"front": 0.0, "rear": 0.0}
        self.safety_prev = SafetyState.RUN
        self.stop_started_s = -1.0
        self.v_prev = 0.0
        self.braking_steps = 0

    def safety(self, controller: Supervised, t: float, pos: float, span: int) -> None:
        """The thermal supervisor's stop and resume."""
        safety = controller.safety_state
        if safety is not SafetyState.RUN and self.safety_prev is SafetyState.RUN:
            self.stop_started_s = t
            self.log.emit(EventKind.THERMAL_STOP, t, pos, span, controller.safety.reason)
        if safety is SafetyState.RUN and self.safety_prev is not SafetyState.RUN:
            self.log.emit(
                EventKind.THERMAL_RESUME,
                t,
                pos,
                span,
                details.thermal_resume(t - self.stop_started_s, controller.safety.resume_reason),
            )
        self.safety_prev = safety

    def plant(self, plant: SimulatedPlant, measurement: Measurement, t: float) -> None:
        """What the plant did that it should not (speed, drive, temperatures, battery)."""
        st, last, log = plant.state, plant.last, self.log
        span, pos, v = last.span_index, st.position_m, st.speed_m_per_s
        env = self.envelope
        robot = self.drivetrain.robot
        reference, braking = env.reference_at(env.index_at(pos))
        self.braking_steps = self.braking_steps + 1 if last.mode is Mode.BRAKE else 0
        # short of braking only where the route brakes (not in the servo segment after a foot)
        short = braking and braking_short(
            v, self.v_prev, reference, self.tolerance, self.braking_steps
        )
        self.v_prev = v
        log.edge(
            "shortfall",
            EventKind.BRAKING_CAPACITY_SHORTFALL,
            short,
            t,
            pos,
            span,
            partial(details.braking_shortfall, measurement.slope_angle_rad, v),
        )
        log.edge("drive", EventKind.DRIVE_CAPACITY_SHORTFALL, last.drive_limited, t, pos, span)
        log.edge(
            "overspeed",
            EventKind.OVERSPEED,
            v > robot.max_speed_m_per_s,
            t,
            pos,
            span,
            partial(details.overspeed, v),
        )
        dt = self.drivetrain
        for name, tw, ts, rms, motor in (
            ("front", st.winding_front_c, st.housing_front_c, last.current_rms_front_a, dt.front),
            ("rear", st.winding_rear_c, st.housing_rear_c, last.current_rms_rear_a, dt.rear),
        ):
            log.edge(
                f"tw_{name}",
                EventKind.WINDING_LIMIT_EXCEEDED,
                tw > motor.max_winding_temperature_c,
                t,
                pos,
                span,
                partial(details.winding_limit, name, tw),
            )
            log.edge(
                f"enc_{name}",
                EventKind.ENCODER_LIMIT_EXCEEDED,
                ts > robot.encoder_max_temperature_c,
                t,
                pos,
                span,
                partial(details.encoder_limit, name, ts),
            )
            w = self.ms_window
            self.mean_square[name] = w * self.mean_square[name] + (1.0 - w) * rms * rms
            sustained = math.sqrt(self.mean_square[name])
            run = self.runaway_a[name]
            log.edge(
                f"run_{name}",
                EventKind.THERMAL_RUNAWAY,
                sustained > run,
                t,
                pos,
                span,
                partial(details.thermal_runaway, name, sustained, run),
            )
        log.edge(
            "full",
            EventKind.BATTERY_FULL,
            st.state_of_charge >= robot.battery.max_state_of_charge,
            t,
            pos,
            span,
        )
