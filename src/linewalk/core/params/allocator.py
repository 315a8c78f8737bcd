"""Settings of the look-ahead allocator (strategy ``optimal``, a mission's ``[optimal]`` table).

:mod:`linewalk.control.optimal` describes what each setting does in the plan search.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from linewalk.core.params.base import Record
from linewalk.core.params.records import RobotParams


class AllocatorParams(Record):
    """Settings of the look-ahead allocator."""

    temperature_difference_bound_k: float = Field(default=2.0, gt=0.0, allow_inf_nan=False)
    bound_margin_k: float = Field(default=0.2, ge=0.0, allow_inf_nan=False)
    """planned |ΔT| stays this far inside the bound (model and speed errors) [K]. With the
    descent speed reached at the tower (route_speed_at) the benchmark's largest |ΔT| is
    1.92 K at 0.2 K and 1.95 K at 0.15 K (its four worst rows); 0.3 K costs ≈ 0.5 % energy
    (before, 0.15 K let the heavy robot reach 2.07 K starting from rest on 11.7°)"""
    uncertainty_k: float = Field(default=2.0, ge=0.0, le=10.0, allow_inf_nan=False)
    """k of the bound on the uncertain difference (issue 22 item 3): the plans hold
    |ΔT̂| + k·σ_ΔT ≤ bound − margin, σ_ΔT from the estimator's σ of both windings (0 for an
    estimator that states none), and never aim tighter than half the bound [-]"""
    adhesion_coefficient: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    """wheel-on-wire friction coefficient μ the plans assume (None: the robot's
    ``wheel_adhesion_coefficient``)"""
    segment_m: float = Field(default=10.0, gt=0.0, allow_inf_nan=False)
    horizon_m: float = Field(default=150.0, gt=0.0, allow_inf_nan=False)
    """how far ahead a plan predicts (the rest of the braking run and the run after it, at
    most this far) [m]; a single offset cannot serve much more than a few winding time
    constants, and the plan is re-solved every ``replan_period_s``"""
    winding_margin_k: float = Field(default=5.0, ge=0.0, allow_inf_nan=False)
    """plans keep the windings this far below the winding stop temperature [K]"""
    housing_margin_k: float = Field(default=2.0, ge=0.0, allow_inf_nan=False)
    """plans keep the housings (flange, encoder) this far below the flange stop [K]"""
    current_tolerance_a: float = Field(default=0.01, gt=0.0, allow_inf_nan=False)
    """resolution of the δ search [A]"""
    episode_m: float = Field(default=150.0, gt=0.0, allow_inf_nan=False)
    """the offset is budgeted up to the worst point of the first predicted violation, at most
    this far beyond its start [m]"""
    recovery_m: float = Field(default=0.0, ge=0.0, allow_inf_nan=False)
    """an excess over the bound that already exists may persist (not grow) over this distance
    [m]; beyond it the bound holds again. Without it the plan fights an excess bang-bang."""
    planner: Literal["interval", "qp", "nlp"] = "interval"
    """"interval": one offset up to the worst point, bisection (default); "qp": offsets on
    blocks of the horizon, OSQP (experimental, slower, not better on the benchmark yet);
    "nlp": the offline optimum's NLP over a receding window (:mod:`linewalk.control.optimal.nlp`,
    CasADi and IPOPT)"""
    nlp_horizon_m: float = Field(default=400.0, gt=0.0, le=5000.0, allow_inf_nan=False)
    """the ``nlp`` planner's window reaches at least this far ahead, and on to the end of the
    climb after the current descent when that is farther (at most three times this far) [m]"""
    replan_period_s: float = Field(default=2.0, ge=0.0, allow_inf_nan=False)
    """the plan is re-solved at this period (and on entering a descent); δ is held between"""
    max_descent_speed_m_per_s: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    """highest descent speed the allocator may choose where the channels run out of spare
    capacity at the robot's descent speed (None: it keeps the robot's descent speed) [m/s]"""
    speed_headroom: float = Field(default=0.25, ge=0.0, allow_inf_nan=False)
    """spare braking capacity, as a fraction of the demand, that a faster descent buys"""
    split_at_towers: bool = True
    """where one offset cannot hold the bound across the next tower, plan one before and one
    after it"""
    latest_start: bool = True
    """an offset may wait: start it later when that holds the same excursion more cheaply"""
    near_window_m: float = Field(default=60.0, ge=0.0, allow_inf_nan=False)
    """the bound is held first over this look-ahead, cut at the next tower: a plan that would
    pre-position the difference beyond the bound for what comes later is clipped to it
    (0: off) [m]"""
    servo_split: bool = True
    """split the driving torque on climbs and flats to balance the windings (False: the
    amplifiers' default split in proportion to the normal loads)"""
    servo_balance_time_s: float = Field(default=60.0, gt=0.0, allow_inf_nan=False)
    """on servo segments the split aims to shrink T_w1 − T_w2 by exp(−Δt/τ) per segment [s]"""
    early_resume: bool = True
    """end a thermal stop as soon as the plan predicts the rest of the section can be done
    with both windings and housings ``resume_margin_k`` below the plans' limits (False: the
    supervisor's hysteresis only, as the paper's strategy)"""
    resume_margin_k: float = Field(default=3.0, ge=0.0, allow_inf_nan=False)
    """margin of that prediction, on top of ``winding_margin_k`` and ``housing_margin_k`` [K]"""
    resume_check_period_s: float = Field(default=10.0, gt=0.0, allow_inf_nan=False)
    """how often a holding robot asks that question [s]"""
    plan_clock: Literal["simulated", "threaded"] = "simulated"
    """where plans are solved (control/plan_schedule.py): "simulated" at once in the control
    step, their result used one ``plan_latency_s`` of simulated time later (reproducible; the
    twin's default); "threaded" on a worker thread, used from the first step after it
    finished (the robot's). The control step never waits for a solve either way"""
    plan_latency_s: float | None = Field(default=None, ge=0.0, allow_inf_nan=False)
    """simulated clock: request to use [s] (None: one control period, the earliest a worker's
    plan reaches the next step)"""
    plan_max_age_s: float = Field(default=6.0, gt=0.0, allow_inf_nan=False)
    """a plan solved on a state older than this is not used: the paper's rule brakes instead
    and a ``planner_fallback`` event says so, until a new plan arrives [s]"""

    def adhesion(self, robot: RobotParams) -> float:
        """μ the plans use [-]."""
        if self.adhesion_coefficient is not None:
            return self.adhesion_coefficient
        return robot.wheel_adhesion_coefficient
