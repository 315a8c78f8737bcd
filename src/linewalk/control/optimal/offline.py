"""Offline optimum: the most energy the front converter can return over a whole mission while
every limit and the |T_w1 − T_w2| bound hold, for the controller's model of the same plant.

Transcription (direct, multiple shooting on a position grid, :func:`linewalk.control.optimal.build_route`):
- segments of at most ``grid_m`` along the wire, ending at every tower; on each the mode,
  speed and braking demand are the route's (the robot's descent speed, or the allocator's
  faster one where ``max_descent_speed_m_per_s`` allows it; where the channels cannot hold it,
  the speed at which their full capacity balances gravity);
- on servo segments the front share of the driving force is a control, within the window
  adhesion and the amplifiers leave
  (:func:`linewalk.control.optimal.servo_split`; ``AllocatorParams.servo_split = False``
  fixes it at the amplifiers' default normal-load split);
- states at the segment boundaries: winding and housing temperature of both motors;
- controls on braking segments: the rear mean current i_2 and the rear duty u (one equality
  ties them through the chopper waveform); the front current follows from the force balance
  k_1·I_1 + k_2·i_2 = F/f_ps − T_f1 − T_f2 (the demand is met exactly, or a penalised
  shortfall where it cannot be);
- each segment is the exact zero-order-hold step of the linear two-node network with the copper
  loss R(T_w)·I² held at its start value (the allocator's predictor, so both see one model);
- constraints: front current ≤ eq. 13 EMF limit, converter zero-power limit and rating, derated
  rated current, charge acceptance (at the initial SOC) and adhesion μ·N_front; rear duty ≤ max,
  rear RMS ≤ derated rating, rear force ≤ μ·N_rear; windings ≤ limit − margin; housings ≤ the
  flange stop (and encoder) temperature − margin; |T_w1 − T_w2| ≤ bound (an L1-penalised slack where physics cannot
  hold it, so the optimum keeps the bound wherever it can and reports where it cannot);
- objective: converter output η·((E − V_d)·I_1 − (R_1(T_w1) + R_c)·I_1²)·Δt summed [J].

Solver: CasADi with IPOPT (interior point, exact Hessians by algorithmic differentiation,
MUMPS). Chosen because the problem is a smooth NLP (bilinear R(T)·I², the exponential chopper
waveform) with a few thousand variables and sparse banded structure: IPOPT is the maintained
standard for that size, CasADi gives exact derivatives without hand coding, and both are
packaged wheels. (A QP solver such as OSQP would need the nonlinearity linearised by hand.)

The NLP itself is :class:`linewalk.control.optimal.window_nlp.WindowNLP`, one graph per window length
with the segments' data as parameters: here it runs once over every segment from the initial
temperatures; the online planner ``planner = "nlp"`` runs it over a receding window
(:mod:`linewalk.control.optimal.nlp`).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from linewalk.control.braking import BrakingModel
from linewalk.control.controller import MissionController
from linewalk.control.optimal import (
    NOMINAL_WINDING_RISE_K,
    AllocatorParams,
    Route,
    build_route,
    route_speed_at,
)
from linewalk.control.optimal.offline_result import OfflineResult
from linewalk.control.optimal.window_nlp import (
    BOUND_PENALTY_J_PER_K,
    SERVO_COPPER_WEIGHT,
    SHORTFALL_PENALTY_J_PER_N,
    WindowNLP,
)
from linewalk.control.optimal.window_table import WindowLimits, charge_power_w, segment_table
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.params.mission import run_ambient_c
from linewalk.core.units import joules_to_wh

if TYPE_CHECKING:
    from linewalk.core.drivetrain import Drivetrain
    from linewalk.core.mission import Mission
    from linewalk.core.weather.forecast import PlanForecast

__all__ = [
    "BOUND_PENALTY_J_PER_K",
    "SERVO_COPPER_WEIGHT",
    "SHORTFALL_PENALTY_J_PER_N",
    "OfflineController",
    "OfflineSchedulePolicy",
    "build_offline_controller",
    "offline_optimum",
]


def offline_optimum(
    mission: Mission,
    ambient_c: float | None = None,
    bound_k: float = 2.0,
    grid_m: float = 10.0,
    params: AllocatorParams | None = None,
    max_iterations: int = 500,
    drivetrain: Drivetrain | None = None,
    forecast: PlanForecast | None = None,
    use_forecast: bool = True,
    node_bound_k: tuple[np.ndarray, np.ndarray] | None = None,
) -> OfflineResult:
    """Solve the whole-mission optimum for ``mission`` at ``ambient_c`` [°C] with the ΔT bound
    ``bound_k`` [K] on a grid of ``grid_m`` [m]: the window NLP
    (:class:`linewalk.control.optimal.window_nlp.WindowNLP`) over every segment from the initial
    temperatures. ``drivetrain``: the controller's (then ``ambient_c`` is its ambient); by
    default the mission's, at the forecast's design point where the mission has [weather].

    ``forecast`` (by default the mission's ``[weather]`` on that design point, unless
    ``use_forecast`` is false): each segment's ambient is the forecast's at the expected time
    of its middle, the route travelled from mission time 0 at its speeds without stops (the
    optimum is the benchmark of the online plans, which see the same forecast); the windings
    and housings start at the forecast's air temperature unless the mission gives them.
    ``node_bound_k``: ±(T_w1 − T_w2)'s bounds per route node [K] (a certification's)."""
    cfg = mission.config
    ambient = run_ambient_c(cfg, ambient_c, "offline_optimum(ambient_c=...)")
    params = params or cfg.optimal
    dt = drivetrain
    if dt is None:
        dt, ambient, design = mission.controller_model(ambient, mission.motor_air(ambient_c))
        forecast = design if forecast is None else forecast
    forecast = forecast if use_forecast else None
    model = BrakingModel(dt, ambient)
    route: Route = build_route(
        mission.line,
        model,
        grid_m,
        1e9,
        ambient + NOMINAL_WINDING_RISE_K,
        params.adhesion(dt.robot),
        params.max_descent_speed_m_per_s,
        params.speed_headroom,
        cfg.supervisor,
    )
    route = route.until(route.halt_m)  # the robot halts there: nothing beyond to plan
    t0 = ambient if cfg.initial_temperature_c is None else cfg.initial_temperature_c
    segment_ambient = None
    if forecast is not None:
        segment_ambient = np.array(forecast.along(route.duration_s.tolist(), 0.0))
        if cfg.initial_temperature_c is None:
            t0 = forecast.air_temperature_c(0.0)
    limits = _allocator_limits(mission, dt, params, bound_k, ambient, segment_ambient)
    limits = replace(limits, node_bound_k=node_bound_k)
    table = segment_table(
        route, dt, ambient, params.adhesion(dt.robot), model.rated_front_a, params.servo_split
    )
    nlp = WindowNLP(dt, model.rated_front_a, model.rated_rear_a, len(route.start_m), max_iterations)
    start = time.perf_counter()
    sol = nlp.solve(table, 0, [t0] * 4, limits)
    elapsed = time.perf_counter() - start
    return OfflineResult(
        energy_to_battery_wh=joules_to_wh(sol.energy_j),
        bound_k=bound_k,
        ambient_c=ambient,
        front_current_a=sol.front_current_a,
        rear_mean_current_a=sol.rear_mean_current_a,
        rear_duty=sol.rear_duty,
        servo_front_share=sol.servo_front_share,
        winding_temperature_front_c=sol.state[0],
        winding_temperature_rear_c=sol.state[2],
        housing_temperature_front_c=sol.state[1],
        housing_temperature_rear_c=sol.state[3],
        bound_slack_k=sol.bound_slack_k,
        shortfall_n=sol.shortfall_n,
        thermal_limit_slack_k=sol.thermal_limit_slack_k,
        solver_status="Solve_Succeeded" if sol.success else sol.status,
        solve_time_s=elapsed,
        grid_m=grid_m,
        route=route,
    )


def _allocator_limits(
    mission: Mission,
    dt: Drivetrain,
    params: AllocatorParams,
    bound_k: float,
    ambient: float,
    segment_ambient: np.ndarray | None,
) -> WindowLimits:
    """The allocator's limits, margins included: the optimum is the benchmark of the online
    plans, on the same model and the same limits."""
    cfg, front, rear = mission.config, dt.front, dt.rear
    return WindowLimits(
        bound_k=bound_k,
        winding_limit_c=min(
            front.max_winding_temperature_c,
            rear.max_winding_temperature_c,
            cfg.safety.winding_stop_c,
        )
        - params.winding_margin_k,
        housing_limit_c=min(cfg.safety.flange_stop_c, dt.robot.encoder_max_temperature_c)
        - params.housing_margin_k,
        charge_power_w=charge_power_w(dt),
        ambient_c=ambient,
        segment_ambient_c=segment_ambient,
    )


#: a planned rear mean current below this [A] is "the front brakes alone" (the replay lets the
#: front take the whole demand there, as the plan did, rather than its segment's mean current)
REAR_IDLE_A = 1e-3


class OfflineSchedulePolicy:
    """Replays an offline optimum's front-current schedule by position (strategy
    ``offline-optimum``); MissionController's allocation lets the rear make up the demand.

    Where the plan brakes with the front alone (its rear current ≈ 0) or plans no braking at
    all (a servo segment on which the robot brakes after all: the segment's slope at its middle
    lies below the braking threshold, its start above), the replay asks the front for the whole
    demand now, not the segment's mean current: the demand varies along a segment (the
    catenary's slope), and a mean current held over it leaves the rear braking where the demand
    is above the mean and the front short of the plan's energy (the flat section's spans lost
    3 % to it). Elsewhere the segment's planned current is the target."""

    name = "offline-optimum"

    def __init__(self, result: OfflineResult) -> None:
        self.result = result

    def reset(self) -> None:
        """Nothing to reset: the schedule is a function of position."""

    def front_target_a(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]:
        res = self.result
        k = res.segment_index(m.position_m)
        if not res.braking[k] or res.rear_mean_current_a[k] <= REAR_IDLE_A:
            whole = model.front_current_for_force_a(max(demand_n, 0.0), m.speed_m_per_s > 0.0)
            hard, _ = model.front_limits_a(max(m.speed_m_per_s, 0.0), est.winding_front_c)
            return min(whole, hard), "offline_schedule"
        return float(res.front_current_a[k]), "offline_schedule"


class OfflineController(MissionController):
    """The ``offline-optimum`` strategy's controller: the mission controller replaying an
    offline optimum's front-current schedule, its servo split and (when its settings let it
    choose one) its descent speed; its ``route``'s descent speeds are the references the
    supervisor's envelope is built for."""

    def __init__(
        self,
        mission: Mission,
        drivetrain: Drivetrain,
        ambient_c: float,
        result: OfflineResult,
        params: AllocatorParams,
        period_s: float,
    ) -> None:
        self.offline_result = result
        self.route = result.route
        self._top_speed_m_per_s = params.max_descent_speed_m_per_s
        super().__init__(
            "offline-optimum",
            drivetrain,
            ambient_c,
            OfflineSchedulePolicy(result),
            mission.config.safety,
            period_s,
            preview_line=mission.line,  # the schedule knows the ledger, like `optimal`
            servo_share=self._servo_share,
            descent_speed=None if self._top_speed_m_per_s is None else self._descent_speed,
        )

    def _servo_share(self, m: Measurement, speed_m_per_s: float) -> tuple[float, str]:
        return self.offline_result.servo_front_share_at(m.position_m), "offline_schedule"

    def _descent_speed(self, m: Measurement, reference: float) -> float:
        top = self._top_speed_m_per_s
        assert top is not None
        lead_s = self.model.speed_time_constant_s
        return route_speed_at(self.route, m, lead_s, reference, top, self.period_s)


def build_offline_controller(
    mission: Mission,
    drivetrain: Drivetrain,
    ambient_c: float,
    bound_k: float = 2.0,
    grid_m: float = 10.0,
    result: OfflineResult | None = None,
    params: AllocatorParams | None = None,
    forecast: PlanForecast | None = None,
    period_s: float | None = None,
    node_bound_k: tuple[np.ndarray, np.ndarray] | None = None,
) -> OfflineController:
    """The ``offline-optimum`` strategy: solve (unless ``result`` is given) and replay
    (:class:`OfflineController`); ``forecast``: the weather over the mission
    (:func:`offline_optimum`); ``period_s``: the control period (the mission's step);
    ``node_bound_k``: the solve's tightened bounds per node (:func:`offline_optimum`)."""
    params = params or mission.config.optimal
    result = result or offline_optimum(
        mission,
        ambient_c,
        bound_k,
        grid_m,
        params,
        drivetrain=drivetrain if mission.weather else None,
        forecast=forecast,
        node_bound_k=node_bound_k,
    )  # with [weather], the controller's design point
    step = mission.config.simulation.step_s if period_s is None else period_s
    return OfflineController(mission, drivetrain, ambient_c, result, params, step)
