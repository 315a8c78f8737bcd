"""Building a run's controller and estimator from names: one place for the simulator, the
robot runtime and the check before departure (the same objects run in all three)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from linewalk.control.braking import BrakingModel
from linewalk.control.controller import BrakingPolicy, MissionController, SupervisedController
from linewalk.control.estimation.estimators import PaperMappingEstimator
from linewalk.control.safety.envelope import EnvelopeMap, supervisor_envelope
from linewalk.control.safety.supervised import Supervised
from linewalk.control.safety.supervisor import Supervisor
from linewalk.control.strategies import NaturalSplitPolicy, PaperPolicy
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Estimator
from linewalk.core.mission import Mission
from linewalk.core.params.base import ParameterError, unknown_name
from linewalk.core.params.mission import ESTIMATORS, STRATEGIES

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir
    from linewalk.core.weather.forecast import PlanForecast


def build_estimator(name: str, drivetrain: Drivetrain, air: MotorAir | None = None) -> Estimator:
    """The winding-temperature estimator for a name ('paper-mapping' or 'observer'); the
    observer's model follows ``air``, the weather on the motors, if given."""
    if name == "paper-mapping":
        return PaperMappingEstimator(drivetrain)
    if name == "observer":
        from linewalk.control.estimation.observer import WindingObserver

        return WindingObserver(drivetrain, air=air)
    raise ParameterError(unknown_name("estimator", name, ESTIMATORS))


def controller_ambient(
    mission: Mission, drivetrain: Drivetrain, ambient_c: float, air: MotorAir | None
) -> tuple[Drivetrain, float]:
    """The drivetrain and ambient [°C] the controllers are built with: ``drivetrain`` and
    ``ambient_c`` without weather, else the weather's design point over the mission's expected
    time (:meth:`linewalk.core.weather.air.MotorAir.design`)."""
    if air is None:
        return drivetrain, ambient_c
    from linewalk.core.weather.air import expected_duration_s

    return air.design(drivetrain, expected_duration_s(mission.line, mission.robot))


def plan_forecast(air: MotorAir | None, drivetrain: Drivetrain) -> PlanForecast | None:
    """The forecast the planners propagate over their horizon (None without weather), on the
    controllers' design-point ``drivetrain`` (:func:`controller_ambient`)."""
    if air is None:
        return None
    from linewalk.core.weather.forecast import PlanForecast

    return PlanForecast(air, drivetrain)


def build_controller(
    strategy: str,
    mission: Mission,
    drivetrain: Drivetrain,
    ambient_c: float,
    forecast: PlanForecast | None = None,
) -> Supervised:
    """The controller for a strategy name (one of ``linewalk.core.mission.STRATEGIES``), with the
    supervisor above it (:func:`supervise`); ``forecast`` for the planners (:func:`plan_forecast`)."""
    return supervise(
        strategy_controller(strategy, mission, drivetrain, ambient_c, forecast),
        mission,
        drivetrain,
        ambient_c,
    )


def supervise(
    inner: SupervisedController, mission: Mission, drivetrain: Drivetrain, ambient_c: float
) -> Supervised:
    """``inner`` with the :class:`Supervisor` above it, its envelope built for this mission
    with ``inner``'s descent speeds (a strategy with a ``route`` plans its own)."""
    if isinstance(inner, Supervised):
        return inner
    if isinstance(inner, MissionController) and inner.preview_line is None:
        # the supervisor knows the ledger: every strategy brakes for the slope at the end of
        # its coming step when that is steeper (the wire's slope jumps at a tower)
        inner.preview_line = mission.line
    cfg = mission.config
    model = BrakingModel(drivetrain, ambient_c)
    envelope = mission_envelope(mission, model, getattr(inner, "route", None))
    return Supervised(
        inner, Supervisor(envelope, model, cfg.supervisor, inner.period_s, mission.line)
    )


def mission_envelope(mission: Mission, model: BrakingModel, route: Any = None) -> EnvelopeMap:
    """The speed envelope of a mission for the controller's model (and a strategy's route)."""
    speed_at = None if route is None else (lambda x: float(route.speed_m_per_s[route.index_at(x)]))
    return supervisor_envelope(
        mission.line,
        model,
        mission.config.supervisor,
        mission.robot.wheel_adhesion_coefficient,
        speed_at,
    )


def strategy_controller(
    strategy: str,
    mission: Mission,
    drivetrain: Drivetrain,
    ambient_c: float,
    forecast: PlanForecast | None = None,
) -> SupervisedController:
    """A strategy's own controller, without the supervisor (see :func:`build_controller`)."""
    cfg = mission.config
    period = cfg.simulation.step_s
    if strategy == "optimal":
        from linewalk.control.optimal import build_optimal_controller

        return build_optimal_controller(
            mission, drivetrain, ambient_c, params=cfg.optimal, forecast=forecast
        )
    if strategy == "offline-optimum":
        from linewalk.running.planning.offline import build_offline_controller

        return build_offline_controller(
            mission,
            drivetrain,
            ambient_c,
            cfg.optimal.temperature_difference_bound_k,
            params=cfg.optimal,
            forecast=forecast,
        )
    policy: BrakingPolicy | None
    if strategy == "servo":
        policy = None
    elif strategy == "baseline":
        policy = NaturalSplitPolicy()
    elif strategy == "paper":
        policy = PaperPolicy(cfg.paper)
    else:
        raise ParameterError(unknown_name("strategy", strategy, STRATEGIES))
    return MissionController(strategy, drivetrain, ambient_c, policy, cfg.safety, period)
