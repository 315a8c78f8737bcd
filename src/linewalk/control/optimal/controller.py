"""Strategy ``optimal``'s controller: MissionController with the allocator's front current on
descents, its torque split on climbs and flats, its descent speed and its early release of a
thermal stop."""

from __future__ import annotations

import copy
import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import TYPE_CHECKING

from linewalk.control.braking import BrakingModel
from linewalk.control.controller import MissionController
from linewalk.control.optimal.core import OptimalAllocator
from linewalk.control.optimal.nlp import plan_nlp, receding_planner
from linewalk.control.optimal.route import Route, route_speed_at
from linewalk.control.optimal.search import Plan
from linewalk.control.plan_schedule import Clock, PlanScheduler
from linewalk.control.safety.stop_and_cool import SafetyState, SafetySupervisor
from linewalk.control.strategies import PaperPolicy
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import (
    MAX_PENDING_EVENTS,
    Command,
    ControlEvent,
    Measurement,
    Mode,
    WindingEstimate,
)
from linewalk.core.line.section import LineSection
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.params.paper import PaperStrategyParams
from linewalk.core.params.safety import SafetyLimits, SupervisorParams
from linewalk.core.vocabulary import Binding, EventKind

#: the observer's adapted R_th2,mod (or learned R_th1, R_th2, C_s) replaces the plans' once one
#: differs by more than this
RETUNE_FRACTION = 0.03
#: the thermal values the observer may learn, as ThermalNetwork names them
LEARNED_FIELDS = (
    "winding_housing_resistance_k_per_w",
    "housing_ambient_resistance_k_per_w",
    "housing_capacity_j_per_k",
)

if TYPE_CHECKING:
    from linewalk.core.mission import Mission
    from linewalk.core.weather.forecast import PlanForecast


class _AllocatorPolicy:
    """The braking policy MissionController calls on descents: front target = I_mpp + δ,
    clipped to the allocator's extra limits (adhesion, charge acceptance).

    δ comes from the newest plan the :class:`PlanScheduler` serves (a plan is requested every
    ``replan_period_s`` and on entering a descent; the step never waits for it). Until the first
    plan of a descent is ready, and whenever a plan failed or is older than ``plan_max_age_s``,
    the paper's rule brakes; the second case is a ``planner_fallback`` event."""

    name = "optimal"

    def __init__(self, owner: OptimalController, paper: PaperStrategyParams) -> None:
        self.owner = owner
        self.reason = ""
        self._fresh = True
        self._planned_at = -math.inf
        self._fallback = PaperPolicy(paper)
        self._served = False  # a plan was used since this descent began
        self._failures_seen = 0
        self._falling_back = False

    def reset(self) -> None:
        self.reason = ""
        self._fresh = True
        self._served = False
        self._fallback.reset()
        self.owner.scheduler.reset()  # plans of the last descent were solved on another state

    def _request(self, t_s: float, m: Measurement) -> None:
        owner = self.owner
        if not (self._fresh or t_s - self._planned_at >= owner.params.replan_period_s - 1e-9):
            return
        last = owner.last_plan
        previous = last.offset_a if last is not None and not self._fresh else 0.0
        if owner.scheduler.request(t_s, owner.plan_solver(m.position_m, previous)):
            self._planned_at = t_s
            self._fresh = False

    def _fall_back(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]:
        """The paper's rule while no plan can be used; an event when one should have been."""
        failures = self.owner.scheduler.failures
        failed = len(failures) > self._failures_seen
        if (self._served or failed) and not self._falling_back:
            why = failures[-1] if failed else "the last plan is older than plan_max_age_s"
            self.owner.note_event(EventKind.PLANNER_FALLBACK, m, f"paper's rule brakes: {why}")
            self._falling_back = True
        self._failures_seen = len(failures)
        target, reason = self._fallback.front_target_a(t_s, dt_s, m, est, model, demand_n)
        self.reason = reason
        return target, reason

    def front_target_a(
        self,
        t_s: float,
        dt_s: float,
        m: Measurement,
        est: WindingEstimate,
        model: BrakingModel,
        demand_n: float,
    ) -> tuple[float, str]:
        self._request(t_s, m)
        scheduled = self.owner.scheduler.current(t_s)
        if scheduled is None:
            return self._fall_back(t_s, dt_s, m, est, model, demand_n)
        plan = scheduled.plan
        self.owner.last_plan = plan
        self._served = True
        self._falling_back = False
        alloc = self.owner.allocator
        tw1, _, tw2, _ = alloc.state
        emf = model.emf_v(m.speed_m_per_s)
        w = alloc.segment_window(emf, max(demand_n, 0.0), m.slope_angle_rad, tw1, tw2)
        lo, hi = w.lower_a, w.upper_a
        nominal = min(max(w.mpp_a, lo), hi) if self.owner.params.planner == "qp" else w.mpp_a
        want = nominal + plan.offset_a
        target = min(max(want, lo), hi) if lo <= hi else hi
        reason = plan.binding
        if not reason.startswith(Binding.BOUND_INFEASIBLE):
            if want > hi + 1e-9 and w.upper_binding != "demand":
                reason = w.upper_binding
            elif want < lo - 1e-9:
                reason = w.lower_binding
        self.reason = reason
        return target, reason


def _solve_nlp(alloc: OptimalAllocator, position_m: float, state: list[float]) -> Plan:
    """The window NLP's plan from ``state`` (the one the request saw; its planner and warm
    start live with the allocator, one solve at a time); a failed solve raises, so the last
    plan stays in force (PlanScheduler)."""
    plan = plan_nlp(alloc, position_m, state)
    if plan is None:
        raise RuntimeError("the window NLP did not converge")
    return plan


def _snapshot(alloc: OptimalAllocator) -> OptimalAllocator:
    """A copy whose plans see the thermal state of now, for a solve on another thread: route,
    tables and caches shared (read-only, or filled idempotently), the model state copied."""
    twin = copy.copy(alloc)
    twin.start = copy.copy(alloc.start)
    twin.start.state = list(alloc.start.state)
    twin.predictor = copy.copy(alloc.predictor)
    twin.predictor.start = twin.start
    return twin


class OptimalController:
    """MissionController-compatible controller for strategy ``optimal``.

    The safety supervisor, mode switching and the channel allocation are MissionController's
    (same as the paper's strategy); the front current is the allocator's. ``compute_times_s``
    records the wall time of each ``step`` call (the benchmark's compute figure)."""

    def __init__(
        self,
        name: str,
        drivetrain: Drivetrain,
        line: LineSection,
        ambient_c: float,
        params: AllocatorParams,
        limits: SafetyLimits,
        control_period_s: float,
        supervisor: SupervisorParams | None = None,
        paper: PaperStrategyParams | None = None,
        forecast: PlanForecast | None = None,
    ) -> None:
        self.name = name
        self.params = params
        self.scheduler: PlanScheduler[Plan] = PlanScheduler(
            Clock(params.plan_clock),
            latency_s=control_period_s if params.plan_latency_s is None else params.plan_latency_s,
            max_age_s=params.plan_max_age_s,
        )
        self._events: deque[ControlEvent] = deque(maxlen=MAX_PENDING_EVENTS)
        self._policy = _AllocatorPolicy(self, paper or PaperStrategyParams())
        faster = params.max_descent_speed_m_per_s is not None
        self.inner = MissionController(
            name,
            drivetrain,
            ambient_c,
            self._policy,
            limits,
            control_period_s,
            preview_line=line,
            descent_speed=self._descent_speed if faster else None,
            early_resume=self.may_resume if params.early_resume else None,
        )
        self.allocator = OptimalAllocator(
            drivetrain, line, ambient_c, params, self.inner.model, limits, supervisor, forecast
        )
        self._line_end_m = line.total_arc_length_m
        self._resume_checked_s = -math.inf
        self.last_plan: Plan | None = None
        self.compute_times_s: list[float] = []
        if params.planner == "nlp":
            receding_planner(self.allocator)  # its NLPs built before departure

    def plan_solver(self, position_m: float, previous_a: float) -> Callable[[], Plan]:
        """The solve of a plan for the braking stretch at ``position_m`` from the state now
        (a snapshot of it on the threaded clock)."""
        if self.params.planner == "nlp":  # its planner keeps the warm start: the state is enough
            return partial(_solve_nlp, self.allocator, position_m, list(self.allocator.state))
        alloc = (
            self.allocator if self.scheduler.clock is Clock.SIMULATED else _snapshot(self.allocator)
        )
        if self.params.planner == "qp":
            return partial(alloc.plan_qp, position_m)
        return partial(alloc.plan, position_m, previous_a)

    @property
    def plan_times_s(self) -> list[float]:
        """Wall time of each plan solve [s] (on the worker, or beside the step in simulation)."""
        return self.scheduler.solve_times_s

    def note_event(self, kind: EventKind, m: Measurement, detail: str) -> None:
        self._events.append(ControlEvent(kind, m.time_s, m.position_m, detail))

    def pop_events(self) -> list[ControlEvent]:
        """This strategy's own events since the last call (the simulator books them)."""
        out = list(self._events)
        self._events.clear()
        return out

    def _descent_speed(self, m: Measurement, reference: float) -> float:
        """The route's descent speed (:func:`route_speed_at`)."""
        return route_speed_at(
            self.allocator.route,
            m,
            self.inner.model.speed_time_constant_s,
            reference,
            self.params.max_descent_speed_m_per_s or reference,
            self.period_s,
        )

    def may_resume(self, m: Measurement, est: WindingEstimate) -> str:
        """The supervisor's early release (``early_resume``): every ``resume_check_period_s``
        while holding, predict the rest of the section from the estimate; release when both
        windings and both housings stay ``resume_margin_k`` below the plans' limits all the
        way (else "": keep cooling)."""
        if m.time_s - self._resume_checked_s < self.params.resume_check_period_s - 1e-9:
            return ""
        self._resume_checked_s = m.time_s
        a = self.allocator
        p = a.peaks_to_end(m.position_m, list(a.state))
        margin = self.params.resume_margin_k
        if (
            p.max_housing_c <= a.housing_limit_c - margin
            and p.max_winding_c <= a.winding_limit_c - margin
        ):
            return (
                f"the rest of the section predicted to peak at {p.max_housing_c:.1f} °C "
                f"housing, {p.max_winding_c:.1f} °C winding"
            )
        return ""

    def powered_braking_split(self, m: Measurement, speed_m_per_s: float) -> tuple[float, str]:
        """The allocator's balancing split for the supervisor's powered braking (as on climbs)."""
        return self.allocator.servo_share(self.inner.previewed(m).slope_angle_rad, speed_m_per_s)

    def applied(self, command: Command) -> None:
        """The supervisor replaced this controller's command (see MissionController.applied):
        the next estimate (the estimator saw the applied command) is where plans start."""
        self.inner.applied(command)

    @property
    def route(self) -> Route:
        """The route the plans run on (its descent speeds are this strategy's references)."""
        return self.allocator.route

    @property
    def period_s(self) -> float:
        return self.inner.period_s

    @property
    def safety(self) -> SafetySupervisor:
        return self.inner.safety

    @property
    def safety_state(self) -> SafetyState:
        return self.inner.safety_state

    def step(self, t_s: float, m: Measurement, est: WindingEstimate) -> Command:
        start = time.perf_counter()
        solves = len(self.scheduler.solve_times_s)
        self._adapt_housing(est)
        self.allocator.update(m, est)
        self._policy.reason = ""
        cmd = self.inner.step(t_s, m, est)
        if cmd.mode is Mode.BRAKE:
            mine = self._policy.reason
            # a capacity shortfall outranks everything (the simulator makes it an event)
            if mine and cmd.binding not in (Binding.CAPACITY_SHORTFALL, Binding.ACCELERATING):
                cmd = replace(cmd, binding=mine)
        elif cmd.mode is Mode.SERVO and cmd.binding != Binding.THERMAL_STOP:
            slope = self.inner.previewed(m).slope_angle_rad  # as the inner controller saw it
            share, why = self.allocator.servo_share(slope, cmd.speed_setpoint_m_per_s)
            cmd = replace(cmd, servo_front_share=share, binding=why or cmd.binding)
        # the control thread's own share: a solve the simulated clock ran inline is the worker's
        solved = sum(self.scheduler.solve_times_s[solves:])
        self.compute_times_s.append(time.perf_counter() - start - solved)
        return cmd

    def _adapt_housing(self, est: WindingEstimate) -> None:
        """Plan with the observer's adapted or learned thermal values (R_th1, R_th2,mod, C_s;
        a NaN one keeps the plans') once one of them moved by RETUNE_FRACTION."""
        fields = LEARNED_FIELDS
        learned = {
            "front": (
                est.winding_housing_resistance_front_k_per_w,
                est.housing_ambient_resistance_front_k_per_w,
                est.housing_capacity_front_j_per_k,
            ),
            "rear": (
                est.winding_housing_resistance_rear_k_per_w,
                est.housing_ambient_resistance_rear_k_per_w,
                est.housing_capacity_rear_j_per_k,
            ),
        }
        dt = self.allocator.dt
        target: dict[str, dict[str, float]] = {}
        moved = False
        for motor, values in learned.items():
            net = getattr(dt, motor).thermal
            target[motor] = {}
            for name, value in zip(fields, values, strict=True):
                now = float(getattr(net, name))
                use = value if math.isfinite(value) and value > 0.0 else now
                target[motor][name] = use
                moved = moved or abs(use / now - 1.0) > RETUNE_FRACTION
        if moved:
            self.allocator.retune_thermal(target["front"], target["rear"])


def build_optimal_controller(
    mission: Mission,
    drivetrain: Drivetrain,
    ambient_c: float,
    bound_k: float | None = None,
    params: AllocatorParams | None = None,
    name: str = "optimal",
    forecast: PlanForecast | None = None,
    period_s: float | None = None,
) -> OptimalController:
    """The ``optimal`` strategy's controller for a :class:`linewalk.core.mission.Mission` (its
    ``[optimal]`` settings unless ``params`` are given; ``bound_k`` overrides the bound);
    ``forecast``: the weather its plans propagate over their horizon (else the measured
    ambient of now holds over it); ``period_s``: the control period (the mission's step)."""
    params = params or mission.config.optimal
    if bound_k is not None:
        params = params.model_copy(update={"temperature_difference_bound_k": bound_k})
    cfg = mission.config
    return OptimalController(
        name,
        drivetrain,
        mission.line,
        ambient_c,
        params,
        cfg.safety,
        cfg.simulation.step_s if period_s is None else period_s,
        cfg.supervisor,
        cfg.paper,
        forecast,
    )
