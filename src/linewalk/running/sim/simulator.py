"""The mission simulator (digital twin): the closed loop of :mod:`linewalk.control.closed_loop` on the
simulated plant, with the record and the events only the plant's truth can give.

    loop = ClosedLoop(controller, estimator, plant.step, plant.measure(0))
    each step:  command → plant → estimate (loop.step)
                book the supervisor's events for the step; watch the truth for events;
                record what happened (truth and estimate at the same t); stop at an ending

The plant's true state is read only for the record and for event detection, never by the
controller or the estimator. Building the controller and estimator from names is the one
assembly, :mod:`linewalk.control.assemble` (the robot runtime, the check and the batch engine use it
too); the record lives in :mod:`linewalk.running.sim.record`, the event detection in
:mod:`linewalk.running.sim.watch`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

from linewalk.control.assemble import (
    build_controller,
    build_estimator,
    controller_setup,
    estimator_name,
    supervise,
)
from linewalk.control.closed_loop import ClosedLoop
from linewalk.control.controller import StrategyController
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervised import Supervised
from linewalk.core import event_details as details
from linewalk.core.interface import Command, Estimator, Measurement, Mode, WindingEstimate
from linewalk.core.mission import Mission
from linewalk.core.params.mission import run_ambient_c
from linewalk.core.vocabulary import EventKind
from linewalk.running.plant.simulated import EnergyFlows, SimulatedPlant
from linewalk.running.sim.record import (
    COLUMNS,
    SAFETY_CODES,
    SIGNAL_UNITS,
    Recorder,
    escalation_code,
)
from linewalk.running.sim.result import EnergyAudit, SimulationResult
from linewalk.running.sim.watch import (
    ESCALATIONS,
    Episode,
    EventLog,
    TruthWatch,
    book_supervisor_events,
)

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir

__all__ = [
    "COLUMNS",
    "ESCALATIONS",
    "SAFETY_CODES",
    "SIGNAL_UNITS",
    "STALL_ABORT_S",
    "simulate",
]

STALL_ABORT_S = 120.0


class Ending(NamedTuple):
    """Why a run stops after a step: the event to report (None: the supervisor's halt, whose
    own event already says why) and its detail."""

    kind: EventKind | None
    detail: str = ""


class _FinalHold:
    """The controller of the final hold: stay clamped at the last tower."""

    def step(self, t_s: float, measurement: Measurement, estimate: WindingEstimate) -> Command:
        return Command(Mode.HOLD)


class _Progress:
    """A tqdm bar over the section's length, or nothing."""

    def __init__(self, on: bool, length_m: float, desc: str) -> None:
        self.bar = None
        if on:
            from tqdm import tqdm

            self.bar = tqdm(total=round(length_m), unit="m", desc=desc, leave=False)

    def update(self, position_m: float, steps: int) -> None:
        if self.bar is not None and steps % 200 == 0:
            self.bar.n = round(position_m)
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


class _Endings:
    """The run's stopping rules after each step (the time limit is the loop's own)."""

    def __init__(self, plant: SimulatedPlant, controller: Supervised, step_s: float) -> None:
        self.plant = plant
        self.controller = controller
        self.step_s = step_s
        self.battery_min = plant.dt.robot.battery.min_state_of_charge
        self.end_m = plant.line.total_arc_length_m - 1e-6
        self.stall_s = 0.0

    def check(self) -> Ending | None:
        st = self.plant.state
        if self.controller.supervisor.halt is not None and st.clamped:
            return Ending(None)  # halted for good by the supervisor (its event says why)
        if st.state_of_charge <= self.battery_min:
            return Ending(EventKind.BATTERY_EMPTY, details.battery_empty(st.state_of_charge))
        still = st.speed_m_per_s <= 0.0 and not st.clamped
        self.stall_s = self.stall_s + self.step_s if still else 0.0
        if self.stall_s >= STALL_ABORT_S:
            return Ending(EventKind.STALLED, details.stalled(self.stall_s))
        if st.position_m >= self.end_m:
            return Ending(EventKind.MISSION_COMPLETE)
        return None


def simulate(
    mission: Mission,
    strategy: str | None = None,
    *,
    ambient_c: float | None = None,
    step_s: float | None = None,
    estimator: Estimator | str | None = None,
    controller: StrategyController | None = None,
    progress: bool = False,
    on_step: Callable[[float, dict[str, float]], None] | None = None,
    air: MotorAir | None = None,
) -> SimulationResult:
    """Run a robot over the mission's section with a strategy; return labelled results.

    ``estimator`` is an object with the Estimator step interface or a name of
    :data:`linewalk.control.assemble.ESTIMATORS` (default: the mission's ``estimator``; "auto":
    the strategy's own). ``air``: the weather on the motors (default: the mission's
    ``[weather]``, its ambient shifted to start at ``ambient_c`` if given); the controllers are
    built for its design point (:func:`linewalk.control.assemble.controller_setup`)."""
    cfg = mission.config
    strategy = strategy or cfg.strategy
    start_c = run_ambient_c(cfg, ambient_c, "simulate(ambient_c=...)")
    air = mission.motor_air(ambient_c) if air is None else air
    setup = controller_setup(mission, start_c, step_s, air, "simulate")
    h = setup.period_s
    drivetrain = mission.drivetrain()
    plant = SimulatedPlant(
        drivetrain,
        mission.line,
        start_c,
        0.0,
        cfg.initial_temperature_c,
        cfg.simulation.seed,
        air,
    )
    ambient = plant.ambient_c
    if estimator is None or isinstance(estimator, str):
        estimator = build_estimator(
            estimator_name(strategy, estimator or cfg.estimator), drivetrain, air
        )
    supervised = (
        build_controller(strategy, setup) if controller is None else supervise(controller, setup)
    )
    line = mission.line
    ids = line.tower_ids
    span_names = [f"#{ids[i]}-#{ids[i + 1]}" for i in range(len(ids) - 1)]
    log = EventLog(span_names)
    per_span = [EnergyFlows() for _ in span_names]
    recovered = [0.0 for _ in span_names]
    recorder = Recorder()
    sup = supervised.supervisor
    watch = TruthWatch(log, drivetrain, sup.envelope, sup.params.speed_tolerance, h)
    endings = _Endings(plant, supervised, h)
    episode = Episode()
    bar = _Progress(progress, line.total_arc_length_m, f"{strategy} @ {ambient:g} °C")
    loop = ClosedLoop(supervised, estimator, plant.step, plant.measure(0.0))
    recorder.record(
        loop.time_s, plant, loop.measurement, loop.command, loop.estimate, SafetyState.RUN
    )
    hold_until_s = math.inf  # the final hold's end, once the mission is complete
    estimator_events = getattr(estimator, "pop_events", None) or tuple
    for _ in range(math.ceil((cfg.simulation.max_time_s + cfg.simulation.final_hold_s) / h)):
        t_before, pos_before, span_before = loop.time_s, plant.state.position_m, plant.geometry[0]
        step = loop.step(h)
        t, last = step.time_s, plant.last
        holding = math.isfinite(hold_until_s)
        if not holding:
            # what the supervisor decided for this step, where it decided it
            book_supervisor_events(log, episode, supervised, t_before, pos_before, span_before)
        for ev in estimator_events():  # the estimator's own (the observer's adaptation)
            log.emit(ev.kind, ev.time_s, ev.position_m, last.span_index, ev.detail, ev.data)
        per_span[last.span_index].add(last.flows)
        recovered[last.span_index] += last.recovered_j
        episode.add(last.flows)
        if not holding:
            watch.safety(supervised, t, plant.state.position_m, last.span_index)
        watch.plant(plant, step.measurement, t)
        recorder.record(
            t,
            plant,
            step.measurement,
            step.command,
            step.estimate,
            supervised.safety_state,
            escalation_code(sup),
        )
        bar.update(plant.state.position_m, len(recorder.rows))
        if on_step is not None:
            on_step(t, recorder.last())
        if holding:
            if t + 1e-9 >= hold_until_s:
                break
            continue
        ending = endings.check()
        if ending is not None:
            if ending.kind is not None:
                log.emit(ending.kind, t, plant.state.position_m, last.span_index, ending.detail)
            if ending.kind is EventKind.MISSION_COMPLETE and cfg.simulation.final_hold_s > 0.0:
                hold_until_s = t + cfg.simulation.final_hold_s
                loop.controller = _FinalHold()
                continue
            break
    else:
        log.emit(
            EventKind.TIMEOUT,
            loop.time_s,
            plant.state.position_m,
            plant.last.span_index,
            details.timeout(cfg.simulation.max_time_s),
        )
    episode.close(log, loop.time_s, plant.state.position_m)
    bar.close()
    total = EnergyFlows()
    for flows in per_span:
        total.add(flows)
    audit = EnergyAudit(total, tuple(zip(span_names, per_span, strict=True)), tuple(recovered))
    robot = drivetrain.robot
    metadata = {
        "mission": mission.config.name,
        "strategy": strategy,
        "ambient_temperature_c": ambient,
        **(
            {}
            if air is None
            else {"weather": air.weather.source, "model_ambient_c": setup.ambient_c}
        ),
        "step_s": h,
        "estimator": type(estimator).__name__,
        "robot": robot.name,
        "source": mission.source,
        "signal_units": SIGNAL_UNITS,
        "span_names": span_names,
        "tower_positions_m": list(line.tower_arc_positions_m),
        "max_speed_m_per_s": robot.max_speed_m_per_s,
        "speed_tolerance": sup.params.speed_tolerance,
    }
    return SimulationResult(recorder.signals(), tuple(log.events), audit, metadata, sup.envelope)
