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
from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from linewalk.control.assemble import (
    ControllerSetup,
    build_controller,
    build_estimator,
    controller_setup,
    estimator_name,
    supervise,
)
from linewalk.control.closed_loop import ClosedLoop, LoopStep
from linewalk.control.controller import StrategyController
from linewalk.control.safety.stop_and_cool import SafetyState
from linewalk.control.safety.supervised import Supervised
from linewalk.core import event_details as details
from linewalk.core.interface import (
    Command,
    ControlEvent,
    Estimator,
    Measurement,
    Mode,
    WindingEstimate,
)
from linewalk.core.mission import Mission
from linewalk.core.params.mission import SimulationSettings, run_ambient_c
from linewalk.core.vocabulary import EventKind
from linewalk.running.plant.simulated import EnergyFlows, SimulatedPlant
from linewalk.running.sim.certify import certified_offline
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


class _Run:
    """One run's books: the event log, the energy by span, the record, the truth watch and the
    endings, fed once per step (:meth:`book`) and closed into a result (:meth:`close`)."""

    def __init__(
        self, mission: Mission, plant: SimulatedPlant, supervised: Supervised, h: float
    ) -> None:
        ids = mission.line.tower_ids
        self.span_names = [f"#{ids[i]}-#{ids[i + 1]}" for i in range(len(ids) - 1)]
        self.log = EventLog(self.span_names)
        self.per_span = [EnergyFlows() for _ in self.span_names]
        self.recovered = [0.0 for _ in self.span_names]
        self.recorder = Recorder()
        self.plant = plant
        self.supervised = supervised
        sup = supervised.supervisor
        self.watch = TruthWatch(self.log, plant.dt, sup.envelope, sup.params.speed_tolerance, h)
        self.endings = _Endings(plant, supervised, h)
        self.episode = Episode()

    def book(
        self,
        step: LoopStep,
        before: tuple[float, float, int],
        holding: bool,
        estimator_events: Callable[[], Iterable[ControlEvent]],
    ) -> None:
        """Book one step: what the supervisor decided, where it decided it (``before``: time,
        position and span at the step's start); the estimator's own events; the energy; the
        truth watch; the record."""
        plant, supervised, last, t = self.plant, self.supervised, self.plant.last, step.time_s
        if not holding:
            book_supervisor_events(self.log, self.episode, supervised, *before)
        for ev in estimator_events():  # the estimator's own (the observer's adaptation)
            self.log.emit(ev.kind, ev.time_s, ev.position_m, last.span_index, ev.detail, ev.data)
        self.per_span[last.span_index].add(last.flows)
        self.recovered[last.span_index] += last.recovered_j
        self.episode.add(last.flows)
        if not holding:
            self.watch.safety(supervised, t, plant.state.position_m, last.span_index)
        self.watch.plant(plant, step.measurement, t)
        self.recorder.record(
            t,
            plant,
            step.measurement,
            step.command,
            step.estimate,
            supervised.safety_state,
            escalation_code(supervised.supervisor),
        )

    def close(self, t_s: float) -> EnergyAudit:
        """End the open episode at ``t_s``; the energy audit of the run and of every span."""
        self.episode.close(self.log, t_s, self.plant.state.position_m)
        total = EnergyFlows()
        for flows in self.per_span:
            total.add(flows)
        spans = tuple(zip(self.span_names, self.per_span, strict=True))
        return EnergyAudit(total, spans, tuple(self.recovered))


def _closed_loop(
    run: _Run,
    loop: ClosedLoop,
    settings: SimulationSettings,
    bar: _Progress,
    on_step: Callable[[float, dict[str, float]], None] | None,
    estimator_events: Callable[[], Iterable[ControlEvent]],
) -> None:
    """The closed loop, step by step, to an ending, the final hold's end or the time limit."""
    plant, h = run.plant, run.endings.step_s
    hold_until_s = math.inf  # the final hold's end, once the mission is complete
    for _ in range(math.ceil((settings.max_time_s + settings.final_hold_s) / h)):
        before = (loop.time_s, plant.state.position_m, plant.geometry[0])
        step = loop.step(h)
        t, holding = step.time_s, math.isfinite(hold_until_s)
        run.book(step, before, holding, estimator_events)
        bar.update(plant.state.position_m, len(run.recorder.rows))
        if on_step is not None:
            on_step(t, run.recorder.last())
        if holding:
            if t + 1e-9 >= hold_until_s:
                return
            continue
        ending = run.endings.check()
        if ending is None:
            continue
        if ending.kind is not None:
            run.log.emit(
                ending.kind, t, plant.state.position_m, plant.last.span_index, ending.detail
            )
        if ending.kind is not EventKind.MISSION_COMPLETE or settings.final_hold_s <= 0.0:
            return
        hold_until_s = t + settings.final_hold_s
        loop.controller = _FinalHold()
    run.log.emit(
        EventKind.TIMEOUT,
        loop.time_s,
        plant.state.position_m,
        plant.last.span_index,
        details.timeout(settings.max_time_s),
    )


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
    drivetrain = mission.drivetrain()  # the robot the controller believes
    plant = SimulatedPlant(
        mission.plant_drivetrain(),  # the robot the plant is ([plant]; else the same)
        mission.line,
        start_c,
        0.0,
        cfg.initial_temperature_c,
        cfg.simulation.seed,
        air,
    )
    # the estimator by name (an object passed in: the replays of a certification use the
    # mission's estimator name)
    named = estimator_name(
        strategy, (estimator if isinstance(estimator, str) else None) or cfg.estimator
    )
    if estimator is None or isinstance(estimator, str):
        estimator = build_estimator(named, drivetrain, air)
    if controller is None and strategy == OFFLINE_OPTIMUM:
        controller = _certified_offline_controller(mission, setup, ambient_c, step_s, air, named)
    supervised = (
        build_controller(strategy, setup) if controller is None else supervise(controller, setup)
    )
    run = _Run(mission, plant, supervised, setup.period_s)
    bar = _Progress(
        progress, mission.line.total_arc_length_m, f"{strategy} @ {plant.ambient_c:g} °C"
    )
    loop = ClosedLoop(supervised, estimator, plant.step, plant.measure(0.0))
    run.recorder.record(
        loop.time_s, plant, loop.measurement, loop.command, loop.estimate, SafetyState.RUN
    )
    estimator_events = getattr(estimator, "pop_events", None) or tuple
    _closed_loop(run, loop, cfg.simulation, bar, on_step, estimator_events)
    audit = run.close(loop.time_s)
    bar.close()
    sup = supervised.supervisor
    metadata = _metadata(
        mission,
        strategy,
        setup,
        plant,
        estimator,
        run.span_names,
        sup.params.speed_tolerance,
        supervised.inner,
    )
    return SimulationResult(
        run.recorder.signals(), tuple(run.log.events), audit, metadata, sup.run_envelope()
    )


#: the strategy whose plan is certified by its replay (:mod:`linewalk.running.sim.certify`)
OFFLINE_OPTIMUM = "offline-optimum"


def _certified_offline_controller(
    mission: Mission,
    setup: ControllerSetup,
    ambient_c: float | None,
    step_s: float | None,
    air: MotorAir | None,
    estimator: str,
) -> StrategyController:
    """The ``offline-optimum`` strategy's controller with its plan certified: replayed in this
    plant and resolved with the bound tightened until the replay holds it
    (:func:`linewalk.running.sim.certify.certified_offline`)."""
    from linewalk.control.optimal.offline import OfflineController, build_offline_controller
    from linewalk.control.optimal.offline_result import OfflineResult

    cfg = mission.config

    def build(
        result: OfflineResult | None, bounds: tuple[np.ndarray, np.ndarray] | None = None
    ) -> OfflineController:
        return build_offline_controller(
            mission,
            setup.drivetrain,
            setup.ambient_c,
            cfg.optimal.temperature_difference_bound_k,
            result=result,
            params=cfg.optimal,
            forecast=setup.forecast,
            period_s=setup.period_s,
            node_bound_k=bounds,
        )

    def replay(result: OfflineResult) -> SimulationResult:
        return simulate(
            mission,
            OFFLINE_OPTIMUM,
            ambient_c=ambient_c,
            step_s=step_s,
            estimator=estimator,
            controller=build(result),
            air=air,
        )

    certified, _ = certified_offline(lambda b: build(None, b).offline_result, replay)
    return build(certified)


def _metadata(
    mission: Mission,
    strategy: str,
    setup: ControllerSetup,
    plant: SimulatedPlant,
    estimator: Estimator,
    span_names: list[str],
    speed_tolerance: float,
    controller: object = None,
) -> dict[str, object]:
    """What the result records about its run (the ``metadata`` of :class:`SimulationResult`)."""
    air, robot, line = plant.air, plant.dt.robot, mission.line
    own, plant_robot = mission.robot_names()
    return {
        "mission": mission.config.name,
        "strategy": strategy,
        "ambient_temperature_c": plant.ambient_c,
        **(
            {}
            if air is None
            else {"weather": air.weather.source, "model_ambient_c": setup.ambient_c}
        ),
        "step_s": setup.period_s,
        "estimator": type(estimator).__name__,
        "robot": own,
        "plant_robot": plant_robot,
        "source": mission.source,
        "signal_units": SIGNAL_UNITS,
        "span_names": span_names,
        "tower_positions_m": list(line.tower_arc_positions_m),
        "max_speed_m_per_s": robot.max_speed_m_per_s,
        "speed_tolerance": speed_tolerance,
        "assumed": assumptions(mission, air),
        **_offline_summary(controller),
        **_learned(estimator),
    }


def _offline_summary(controller: object) -> dict[str, object]:
    """An offline optimum's summary (its certification included) where the run replayed one."""
    result = getattr(controller, "offline_result", None)
    return {} if result is None else {"offline_optimum": result.summary()}


def _learned(estimator: Estimator) -> dict[str, object]:
    """``{"learned": …}``: what the estimator learned of each motor (issue 22), if it learns."""
    learning = getattr(estimator, "learning", None)
    if learning is None or not getattr(learning, "learners", None):
        return {}
    return {"learned": learning.summary()}


def assumptions(mission: Mission, air: MotorAir | None) -> dict[str, str]:
    """What a run assumed, in words (issue 24): the wire it rode, the weather on the motors, the
    housing-to-air model, the robot file the controller was given and the plant's robot."""
    cfg, robot = mission.config, mission.robot
    if air is None:
        weather = f"constant ambient {cfg.ambient_temperature_c:g} °C, still air, no sun"
        housing = (
            "the datasheet's R_th2 (the motor on its test plate) × "
            f"{robot.housing_ambient_thermal_resistance_factor:g} (the robot file's "
            "housing_ambient_thermal_resistance_factor)"
        )
    else:
        weather = air.weather.source
        housing = f"the housing model in wind and sun ({robot.housing!r} housing, CIGRE TB 601)"
    wire = {
        "loaded": "the wire bending under the robot (loaded)",
        "unloaded": "the ledger's catenary (unloaded)",
    }.get(cfg.line_model, cfg.line_model)
    own, plant_robot = mission.robot_names()
    return {
        "wire_model": wire,
        "weather": weather,
        "housing_model": housing,
        "robot_file": f"{cfg.robot} ({own})",
        "plant_robot": plant_robot,
    }
