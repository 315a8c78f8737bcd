"""Look-ahead braking allocator (strategy ``optimal``): hold |T_w1 − T_w2| within a bound at the
least cost in recovered energy, within the electrical and adhesion limits, steering away from
the thermal limits as far as a split of the load can, and say which constraint binds.

Idea. The energy the front converter returns per second, η·((E − V_d)·I_1 − (R_1 + R_c)·I_1²),
is a concave parabola in the front current with its top at the maximum-power current I_mpp;
a deviation δ = I_1 − I_mpp costs η·(R_1 + R_c)·δ² of power, nothing else. The rear chopper
takes whatever braking force the front leaves. So the allocator's one decision is δ, and the
cheapest way to keep a temperature bound is the smallest |δ| that keeps it, spread over the
descent rather than spent at the moment the bound is reached.

Every control step (a plan every ``replan_period_s``) it
1. takes the mission estimator's winding and housing temperatures (the observer's, by default)
   as the state its plans start from; it keeps no thermal model of its own;
2. predicts both windings along the ledger ahead (at most ``horizon_m``): the rest of the
   current braking stretch and the climb or flat that follows it (servo mode, with the torque
   split described below), on segments of at most ``segment_m`` that end at every tower, at
   the route's speed (the robot's descent speed; faster where ``max_descent_speed_m_per_s``
   allows it and the channels run short; where they cannot hold it, the speed at which their
   full capacity balances gravity);
3. applies I_1 = clip(I_mpp + δ, lower, upper) on the braking segments up to the worst point
   of the first predicted excursion beyond the bound (I_mpp after it: later plans shape later
   segments), where "upper" collects the front's hard limits (eq. 13 EMF, converter, derated
   rated current, battery charge acceptance, wheel adhesion μ·N_front) and "lower" is what the
   front must take when the rear is saturated (duty, rated RMS current, adhesion μ·N_rear).
   Every predicted T_w1 − T_w2 is then non-decreasing in δ, so the δ that keep the bound form
   an interval found by bisection; the allocator takes the point of it nearest 0, or a later
   start of the offset when that is cheaper (``latest_start``);
4. if no δ holds the bound it balances the two sides' violations, splits the offset at the
   next tower where one cannot serve both sides of it (``split_at_towers``), and reports
   ``bound_infeasible:<reason>``; then holds the bound over the near window
   (``near_window_m``) first, and moves δ toward equal peak temperatures when a winding or
   housing heads for its limit (``thermal_limit_ahead``, within the bound);
5. brakes for the ledger's slope at the end of the coming step when it is steeper (preview,
   ``MissionController.preview_line``).

On climbs and flats (servo mode) it splits the driving torque (``Command.servo_front_share``):
each servo segment takes the front share that brings T_w1 − T_w2 toward zero with the time
constant :attr:`AllocatorParams.servo_balance_time_s`, inside the window that adhesion and the
amplifiers leave (:func:`servo_split`, :func:`balancing_share`). The plans of step 2 predict
the servo segments with the same law, so a descent may end with a difference the following
climb removes. docs/control.md has the measured effect of each piece.

Modules: :mod:`.route` (the ledger ahead, descent speeds), :mod:`.split` (servo-split physics),
:mod:`.chopper` (the rear chopper's tables), :mod:`.propagator` (the exact thermal step),
:mod:`.plan_state` (step 1), :mod:`.predictor` (step 2 and the segment windows, with its
records in :mod:`.records` and the adhesion limits in :mod:`.limits`), :mod:`.search` and
:mod:`.interval` (steps 3 and 4), :mod:`.qp` (the experimental QP planner), :mod:`.nlp` (the
receding-horizon NLP planner, ``planner = "nlp"``: the offline optimum's formulation over a
window, :mod:`linewalk.control.optimal.window_nlp`), :mod:`.core` (the planning core) and
:mod:`.controller` (the controller, step 5; its plans go through
:class:`linewalk.control.plan_schedule.PlanScheduler`, off the control step). The settings
are :class:`linewalk.core.params.allocator.AllocatorParams`.
"""

from linewalk.control.optimal.chopper import CHOPPER_TABLE_STEP_K, ChopperTable
from linewalk.control.optimal.controller import OptimalController, build_optimal_controller
from linewalk.control.optimal.core import OptimalAllocator
from linewalk.control.optimal.predictor import FRACTION_STEPS, Prediction, SegmentWindow
from linewalk.control.optimal.propagator import Propagator, StepCoefficients
from linewalk.control.optimal.route import (
    DESCENT_SPEED_RAMP_M_PER_S2,
    NOMINAL_WINDING_RISE_K,
    Route,
    build_route,
    route_speed_at,
)
from linewalk.control.optimal.search import Plan
from linewalk.control.servo_split import (
    ServoCurrents,
    ServoSplit,
    balancing_share,
    servo_currents_a,
    servo_split,
)
from linewalk.core.params.allocator import AllocatorParams

__all__ = [
    "CHOPPER_TABLE_STEP_K",
    "DESCENT_SPEED_RAMP_M_PER_S2",
    "FRACTION_STEPS",
    "NOMINAL_WINDING_RISE_K",
    "AllocatorParams",
    "ChopperTable",
    "OptimalAllocator",
    "OptimalController",
    "Plan",
    "Prediction",
    "Propagator",
    "Route",
    "SegmentWindow",
    "ServoCurrents",
    "ServoSplit",
    "StepCoefficients",
    "balancing_share",
    "build_optimal_controller",
    "build_route",
    "route_speed_at",
    "servo_currents_a",
    "servo_split",
]
