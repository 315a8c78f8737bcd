"""Assembly: the controller side of a run — estimator, strategy, supervisor and the planners —
built from a mission, in one place for the simulator, the robot runtime, the check before
departure, the start window and the batch engine (the same objects run in all of them).

    setup = controller_setup(mission, ambient_c, step_s, air)     # what every part is built on
    controller = build_controller("paper", setup)                 # the strategy + its supervisor
    estimator = build_estimator(estimator_name("paper", "auto"), mission.drivetrain(), air)

Strategies and estimators are found by name in registries: :data:`STRATEGIES` maps a name to a
:class:`StrategyEntry` (a factory of the strategy's own controller from a
:class:`ControllerSetup`, and the estimator it runs with under "auto"), :data:`ESTIMATORS` a
name to a factory ``(drivetrain, air) -> Estimator``. A new strategy joins with
:func:`register_strategy`; nothing here changes. Everything a controller needs — the control
period, the line for its slope preview and its plans, the forecast — is in the setup it is
built from; nothing is pushed into a controller after construction.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from linewalk.control.braking import BrakingModel
from linewalk.control.controller import BrakingPolicy, MissionController, StrategyController
from linewalk.control.estimation.brake_resistor import BrakeResistorEstimator
from linewalk.control.estimation.estimators import PaperMappingEstimator
from linewalk.control.estimation.observer import WindingObserver
from linewalk.control.optimal.controller import build_optimal_controller
from linewalk.control.optimal.offline import build_offline_controller
from linewalk.control.safety.envelope import EnvelopeMap, supervisor_envelope
from linewalk.control.safety.resistor_guard import ResistorGuard
from linewalk.control.safety.supervised import Supervised
from linewalk.control.safety.supervisor import Supervisor
from linewalk.control.strategies import NaturalSplitPolicy, PaperPolicy
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Estimator
from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError, unknown_name
from linewalk.core.params.estimation import LearningTuning
from linewalk.core.params.mission import add_strategy_name, run_ambient_c, run_step_s

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir
    from linewalk.core.weather.forecast import PlanForecast

__all__ = [
    "ESTIMATORS",
    "STRATEGIES",
    "ControllerSetup",
    "StrategyEntry",
    "build_controller",
    "build_estimator",
    "controller_setup",
    "estimator_name",
    "mission_envelope",
    "register_strategy",
    "supervise",
]


@dataclass(frozen=True)
class ControllerSetup:
    """What every controller of a run is built from."""

    mission: Mission
    #: the controllers' model of the robot: the mission's, at the weather's design point (R_th2
    #: at its weakest wind) where the mission has ``[weather]``
    drivetrain: Drivetrain
    #: the controllers' ambient [°C]: the run's, or the weather's design point
    ambient_c: float
    #: the control period [s]: the run's step
    period_s: float
    #: the weather the planners propagate over their horizon (None: the measured ambient holds)
    forecast: PlanForecast | None = None

    def braking_model(self) -> BrakingModel:
        """The controllers' braking model (their drivetrain at their ambient)."""
        return BrakingModel(self.drivetrain, self.ambient_c)


def controller_setup(
    mission: Mission,
    ambient_c: float | None = None,
    step_s: float | None = None,
    air: MotorAir | None = None,
    source: str = "run",
) -> ControllerSetup:
    """The setup of a run's controllers: ``ambient_c`` and ``step_s`` (the mission's if None,
    else checked as its fields are), ``air`` the weather on the motors (None: one constant
    ambient in still air; the controllers are built on its design point,
    :meth:`linewalk.core.mission.Mission.controller_model`)."""
    cfg = mission.config
    ambient = run_ambient_c(cfg, ambient_c, f"{source}(ambient_c=...)")
    step = run_step_s(cfg, step_s, f"{source}(step_s=...)")
    drivetrain, model_ambient, forecast = mission.controller_model(ambient, air)
    return ControllerSetup(mission, drivetrain, model_ambient, step, forecast)


# ------------------------------------------------------------------------------- strategies
StrategyFactory = Callable[[ControllerSetup], StrategyController]


@dataclass(frozen=True)
class StrategyEntry:
    """A strategy: the factory of its own controller, and the estimator it runs with when the
    mission's ``estimator`` is "auto"."""

    factory: StrategyFactory
    estimator: str = "paper-mapping"


def _mission_controller(
    name: str, setup: ControllerSetup, policy: BrakingPolicy | None
) -> MissionController:
    cfg = setup.mission.config
    return MissionController(
        name,
        setup.drivetrain,
        setup.ambient_c,
        policy,
        cfg.safety,
        setup.period_s,
        preview_line=setup.mission.line,
    )


def _servo(setup: ControllerSetup) -> MissionController:
    return _mission_controller("servo", setup, None)


def _baseline(setup: ControllerSetup) -> MissionController:
    return _mission_controller("baseline", setup, NaturalSplitPolicy())


def _paper(setup: ControllerSetup) -> MissionController:
    return _mission_controller("paper", setup, PaperPolicy(setup.mission.config.paper))


def _optimal(setup: ControllerSetup) -> StrategyController:
    return build_optimal_controller(
        setup.mission,
        setup.drivetrain,
        setup.ambient_c,
        forecast=setup.forecast,
        period_s=setup.period_s,
    )


def _offline(setup: ControllerSetup) -> StrategyController:
    cfg = setup.mission.config
    return build_offline_controller(
        setup.mission,
        setup.drivetrain,
        setup.ambient_c,
        cfg.optimal.temperature_difference_bound_k,
        params=cfg.optimal,
        forecast=setup.forecast,
        period_s=setup.period_s,
    )


#: strategy name → its entry; the paper's three first (servo drive everywhere, the unpowered
#: baseline, the paper's section-5 rule), then the look-ahead allocator and the offline optimum,
#: which run with the observer that belongs to them (it follows the winding through transients,
#: where the paper's mapping jumps to the steady state at once, and leads the lagging flange)
STRATEGIES: dict[str, StrategyEntry] = {
    "servo": StrategyEntry(_servo),
    "baseline": StrategyEntry(_baseline),
    "paper": StrategyEntry(_paper),
    "optimal": StrategyEntry(_optimal, "observer"),
    "offline-optimum": StrategyEntry(_offline, "observer"),
}


def register_strategy(
    name: str, factory: StrategyFactory, estimator: str = "paper-mapping"
) -> None:
    """Add a strategy: ``factory(setup)`` returns its own controller (the step interface plus
    ``safety``/``safety_state``/``period_s``, as :class:`MissionController`); the supervisor is
    put above it here. A mission may then name it (``strategy = "NAME"``)."""
    if estimator not in ESTIMATORS:
        raise ParameterError(unknown_name("estimator", estimator, list(ESTIMATORS)))
    STRATEGIES[name] = StrategyEntry(factory, estimator)
    add_strategy_name(name)


def strategy_entry(name: str) -> StrategyEntry:
    """The registered strategy ``name`` (ParameterError, with the closest name, if none)."""
    entry = STRATEGIES.get(name)
    if entry is None:
        raise ParameterError(unknown_name("strategy", name, list(STRATEGIES)))
    return entry


# ------------------------------------------------------------------------------- estimators
EstimatorFactory = Callable[[Drivetrain, "MotorAir | None"], Estimator]

#: estimator name → factory (drivetrain, weather on the motors) -> estimator: the paper's
#: steady-state mapping, the Kalman observer (its model follows the weather when given) that
#: learns each motor's R_th1 and R_th2 on the way (issue 22, control/estimation/learning.py),
#: and the same observer on the robot file's fixed values
ESTIMATORS: dict[str, EstimatorFactory] = {
    "paper-mapping": lambda drivetrain, air: PaperMappingEstimator(drivetrain),
    "observer": lambda drivetrain, air: WindingObserver(
        drivetrain, air=air, learning=LearningTuning()
    ),
    "observer-fixed": lambda drivetrain, air: WindingObserver(drivetrain, air=air),
}


def estimator_name(strategy: str, estimator: str) -> str:
    """The estimator a strategy runs with: ``estimator`` unless it is "auto" (the strategy's
    own, :attr:`StrategyEntry.estimator`)."""
    if estimator != "auto":
        return estimator
    entry = STRATEGIES.get(strategy)
    return "paper-mapping" if entry is None else entry.estimator


def build_estimator(name: str, drivetrain: Drivetrain, air: MotorAir | None = None) -> Estimator:
    """The winding-temperature estimator ``name`` on ``drivetrain``; the observer's model
    follows ``air``, the weather on the motors, if given."""
    factory = ESTIMATORS.get(name)
    if factory is None:
        raise ParameterError(unknown_name("estimator", name, list(ESTIMATORS)))
    return factory(drivetrain, air)


# ------------------------------------------------------------------------------- the whole
def mission_envelope(mission: Mission, model: BrakingModel, route: object = None) -> EnvelopeMap:
    """The speed envelope of a mission for the controllers' model (and a strategy's route,
    whose descent speeds are its references)."""
    speed_at = None
    if route is not None:
        speeds, index_at = route.speed_m_per_s, route.index_at  # type: ignore[attr-defined]
        speed_at = lambda x: float(speeds[index_at(x)])  # noqa: E731
    return supervisor_envelope(
        mission.line,
        model,
        mission.config.supervisor,
        mission.robot.wheel_adhesion_coefficient,
        speed_at,
    )


def supervise(inner: StrategyController, setup: ControllerSetup) -> Supervised:
    """``inner`` with the :class:`Supervisor` above it, its envelope built for the mission with
    ``inner``'s descent speeds (a strategy with a ``route`` plans its own)."""
    if isinstance(inner, Supervised):
        return inner
    mission = setup.mission
    model = setup.braking_model()
    envelope = mission_envelope(mission, model, getattr(inner, "route", None))
    params = mission.config.supervisor
    resistor = ResistorGuard(BrakeResistorEstimator(model.dt), model, params, setup.period_s)
    supervisor = Supervisor(envelope, model, params, setup.period_s, mission.line, resistor)
    return Supervised(inner, supervisor)


def build_controller(strategy: str, setup: ControllerSetup) -> Supervised:
    """The controller of strategy ``strategy`` with the supervisor above it."""
    return supervise(strategy_entry(strategy).factory(setup), setup)
