"""The allocator's planning core: route, plan start state and predictor wired together, with
the plan searches and the servo split for the step now. Plain numbers in and out."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from linewalk.control.braking import BrakingModel
from linewalk.control.optimal.chopper import ChopperTable
from linewalk.control.optimal.interval import plan_interval
from linewalk.control.optimal.plan_state import PlanState
from linewalk.control.optimal.predictor import Prediction, Predictor, SegmentWindow
from linewalk.control.optimal.propagator import Propagator
from linewalk.control.optimal.qp import plan_qp
from linewalk.control.optimal.route import NOMINAL_WINDING_RISE_K, build_route
from linewalk.control.optimal.search import Plan
from linewalk.control.servo_split import balancing_share, servo_split
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.line.section import LineSection
from linewalk.core.models.motor import no_load_loss_w
from linewalk.core.params.allocator import AllocatorParams
from linewalk.core.params.safety import SafetyLimits, SupervisorParams
from linewalk.core.vocabulary import Binding, InfeasibleReason, bound_infeasible

if TYPE_CHECKING:
    from linewalk.core.weather.forecast import PlanForecast


class OptimalAllocator:
    """The planning core: where plans start (:class:`PlanState`, the estimator's state), route, predictor,
    δ by bisection (:func:`plan_interval`) or QP (:func:`plan_qp`). ``forecast``: the plans'
    ambient over the horizon (:class:`~linewalk.core.weather.forecast.PlanForecast`), else the
    measured ambient of now at every point."""

    def __init__(
        self,
        drivetrain: Drivetrain,
        line: LineSection,
        ambient_c: float,
        params: AllocatorParams,
        model: BrakingModel,
        limits: SafetyLimits,
        supervisor: SupervisorParams | None = None,
        forecast: PlanForecast | None = None,
    ) -> None:
        self.dt = drivetrain
        self.p = params
        self.model = model
        robot = drivetrain.robot
        self.route = build_route(
            line,
            model,
            params.segment_m,
            params.horizon_m,
            ambient_c + NOMINAL_WINDING_RISE_K,
            params.adhesion(robot),
            params.max_descent_speed_m_per_s,
            params.speed_headroom,
            supervisor,
        )
        self._prop_f = Propagator(drivetrain.front)
        self._prop_r = Propagator(drivetrain.rear)
        self.start = PlanState(drivetrain, model, ambient_c, forecast)
        self.predictor = Predictor(
            drivetrain,
            self.route,
            params,
            model,
            limits,
            self.start,
            (self._prop_f, self._prop_r),
        )
        self.bound = params.temperature_difference_bound_k
        self.mu = params.adhesion(robot)
        self.winding_limit_c = self.predictor.winding_limit_c
        self.housing_limit_c = self.predictor.housing_limit_c

    @property
    def state(self) -> list[float]:
        """The model's (T_w1, T_s1, T_w2, T_s2) [°C]."""
        return self.start.state

    @state.setter
    def state(self, value: list[float]) -> None:
        self.start.state = value

    @property
    def ambient_c(self) -> float:
        return self.start.ambient_c

    @property
    def charge_limit_a(self) -> float:
        return self.start.charge_limit_a

    @property
    def predictions(self) -> int:
        """How many rollouts the plans have run."""
        return self.predictor.predictions

    def retune_housing(self, front_k_per_w: float, rear_k_per_w: float) -> None:
        """Plan with these housing-to-ambient resistances R_th2,mod [K/W] from now on (the
        observer's adapted values): the propagators and the predictor's segment steps.
        The nlp planner keeps the model it was built with."""
        self.retune_thermal(
            {"housing_ambient_resistance_k_per_w": front_k_per_w},
            {"housing_ambient_resistance_k_per_w": rear_k_per_w},
        )

    def retune_thermal(self, front: dict[str, float], rear: dict[str, float]) -> None:
        """Plan with these thermal values (ThermalNetwork field → value, SI) from now on (the
        observer's learned R_th1, R_th2,mod and C_s): the propagators and the predictor's
        segment steps. The nlp planner keeps the model it was built with."""
        units = {}
        for name, values in (("front", front), ("rear", rear)):
            unit = getattr(self.dt, name)
            units[name] = replace(unit, thermal=replace(unit.thermal, **values))
        self.dt = replace(self.dt, front=units["front"], rear=units["rear"])
        self.start.dt = self.predictor.dt = self.dt
        self._prop_f.retune(self.dt.front)
        self._prop_r.retune(self.dt.rear)
        self.predictor.refresh_steps()

    def _chopper(self, rear_winding_c: float) -> ChopperTable:
        return self.predictor.chopper.at(rear_winding_c)

    def segment_window(
        self, emf: float, demand: float, slope: float, tw1: float, tw2: float
    ) -> SegmentWindow:
        """See :meth:`Predictor.segment_window`."""
        return self.predictor.segment_window(emf, demand, slope, tw1, tw2)

    def predict(
        self, index: int, offset_a: float, first_fraction: float = 1.0, until: int | None = None
    ) -> Prediction:
        """See :meth:`Predictor.predict`."""
        return self.predictor.predict(index, offset_a, first_fraction, until)

    def peaks_to_end(self, position_m: float, state: list[float]) -> Prediction:
        """See :meth:`Predictor.peaks_to_end`."""
        return self.predictor.peaks_to_end(position_m, state)

    def plan(self, position_m: float, previous_a: float = 0.0) -> Plan:
        """δ for the braking stretch at ``position_m`` (:func:`plan_interval`)."""
        return plan_interval(self.predictor, self.p, position_m, previous_a)

    def plan_qp(self, position_m: float) -> Plan:
        """δ for the braking stretch at ``position_m`` (:func:`plan_qp`)."""
        return plan_qp(self.predictor, self.p, position_m)

    def servo_share(self, slope_angle_rad: float, speed_m_per_s: float) -> tuple[float, str]:
        """The front share of the wheel force for the servo step now, by the law the plans
        assume on servo segments (:func:`balancing_share` over one segment's duration), and the
        binding: ``servo_split`` when it departs from the default split, ``bound_infeasible:
        servo_split_limited`` when the window's edge stops it from holding the bound."""
        tw1, ts1, tw2, ts2 = self.state
        d = tw1 - tw2
        over = abs(d) > self.bound
        limited = bound_infeasible(InfeasibleReason.SERVO_SPLIT_LIMITED)
        if not self.p.servo_split:
            return math.nan, limited if over else Binding.NONE
        sp = servo_split(self.dt, slope_angle_rad, speed_m_per_s, self.mu)
        if sp.lower > sp.upper:
            return math.nan, limited if over else Binding.SERVO_OVERLOADED
        ta = self.ambient_c
        dur = round(self.p.segment_m / max(speed_m_per_s, 0.05), 1)
        f11, f12, _, _, fg1, _ = self._prop_f.coefficients(dur)
        q11, q12, _, _, qg1, _ = self._prop_r.coefficients(dur)
        omega = self.dt.motor_speed_per_speed_rad_per_m * speed_m_per_s
        front, rear = self.dt.front, self.dt.rear
        share = balancing_share(
            f11 * (tw1 - ta) + f12 * (ts1 - ta) - q11 * (tw2 - ta) - q12 * (ts2 - ta),
            fg1,
            qg1,
            front.resistance_ohm(tw1),
            rear.resistance_ohm(tw2),
            no_load_loss_w(front.friction_torque_n_m, omega),
            no_load_loss_w(rear.friction_torque_n_m, omega),
            d * math.exp(-dur / self.p.servo_balance_time_s),
            sp.lower,
            sp.upper,
            sp.front_a0,
            sp.front_a1,
            sp.rear_a0,
            sp.rear_a1,
            sp.nominal,
        )
        at_edge = min(share - sp.lower, sp.upper - share) < 1e-6
        if over and at_edge:
            return share, bound_infeasible(InfeasibleReason.SERVO_SPLIT_LIMITED)
        return share, Binding.SERVO_SPLIT if abs(share - sp.nominal) > 0.01 else ""

    def update(self, m: Measurement, est: WindingEstimate) -> None:
        """See :meth:`PlanState.update`."""
        self.start.update(m, est)
