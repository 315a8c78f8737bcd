"""The kernel's controller side, on one scenario's rows: the paper's mapping estimator, the
stop-and-cool rule, the paper's policy and the mission controller's step
(:class:`linewalk.control.controller.MissionController`) over the braking model of
:mod:`.kernel_braking`, each the same decisions in the same order. Plain Python over arrays:
:mod:`.generate` compiles it.

``p`` is a scenario's parameter row, ``x`` its state row (:mod:`.layout`)."""

from __future__ import annotations

import math

from linewalk.control.estimation.estimators import steady_winding_from_flange_c
from linewalk.core.models.channels import (
    chopper_waveform,
    rear_rms_from_mean_a,
)
from linewalk.core.params.safety import CLAMP_SPEED_FRACTION
from linewalk.running.batch.kernel_braking import (
    allocate,
    braking_demand_n,
    friction_force_n,
    front_current_for_force_a,
    front_force_for_current_n,
    front_limits_a,
    front_unit,
    model_braking_force_n,
    r_rear,
    rear_unit,
    reference_speed,
    required_force_n,
)
from linewalk.running.batch.layout import (
    B_ACCELERATING,
    B_CAPACITY_SHORTFALL,
    B_NONE,
    B_SERVO_START,
    B_TEMPERATURE_DIFFERENCE,
    B_THERMAL_STOP,
    MODE_BRAKE,
    MODE_HOLD,
    MODE_SERVO,
    P_CLAMP_V,
    P_F_TF,
    P_FLANGE_RESUME,
    P_FLANGE_STOP,
    P_H,
    P_M_EFF,
    P_PA_LIMIT,
    P_PA_RATE,
    P_PA_RELEASE,
    P_R_L,
    P_R_TF,
    P_STRATEGY,
    P_TOTAL_M,
    P_W_PER_V,
    P_WIND_RESUME,
    P_WIND_STOP,
    P_Z_FPWM,
    P_Z_MAXDUTY,
    P_Z_R,
    SAFETY_HOLDING,
    SAFETY_RUN,
    SAFETY_STOPPING,
    STOP_FLANGE,
    STOP_WINDING,
    STRATEGY_PAPER,
    STRATEGY_SERVO,
    X_BRAKING,
    X_DIST,
    X_EST_FF,
    X_EST_FR,
    X_EST_WF,
    X_EST_WR,
    X_FLANGE_F,
    X_FLANGE_R,
    X_LB_I,
    X_LB_SET,
    X_LB_SLOPE,
    X_LB_U,
    X_LB_V,
    X_PP_BALANCING,
    X_PP_SHARE,
    X_SAFETY,
    X_SAFETY_REASON,
    X_STARTING,
)
from linewalk.running.batch.line_kernel import geometry_kept

#: MissionController's constants (linewalk.control.controller), as numbers for the kernel
BRAKE_ENTER_MARGIN_N = 2.0
BRAKE_EXIT_MARGIN_N = 0.5
SERVO_START_FRACTION = 0.95
DISTURBANCE_GAIN = 0.3
DISTURBANCE_SLOPE_STEP_RAD = math.radians(0.5)


# ----------------------------------------------------------------------------- estimator, safety
def estimate(p, x, mode, duty, flange_f, flange_r, speed, i_front, i_rear, ambient):
    """PaperMappingEstimator.step: the winding estimates into x."""
    if math.isfinite(flange_f):
        x[X_FLANGE_F] = flange_f
    if math.isfinite(flange_r):
        x[X_FLANGE_R] = flange_r
    ff = x[X_FLANGE_F]
    fr = x[X_FLANGE_R]
    if not math.isfinite(ff):
        ff = ambient
    if not math.isfinite(fr):
        fr = ambient
    omega = p[P_W_PER_V] * abs(speed)
    p0f = p[P_F_TF] * omega
    p0r = p[P_R_TF] * omega
    wf = steady_winding_from_flange_c(front_unit(p), ff, i_front, p0f)
    rms_rear = i_rear
    if mode == MODE_BRAKE and duty > 0.0:
        loop = r_rear(p, fr) + p[P_Z_R]
        u = min(duty, p[P_Z_MAXDUTY])
        wave = chopper_waveform(u, p[P_R_L] / loop, 1.0 / p[P_Z_FPWM])
        rms_rear = rear_rms_from_mean_a(i_rear, wave)
    wr = steady_winding_from_flange_c(rear_unit(p), fr, rms_rear, p0r)
    x[X_EST_WF] = wf
    x[X_EST_WR] = wr
    x[X_EST_FF] = ff
    x[X_EST_FR] = fr


def safety_update(p, x, clamped):
    """SafetySupervisor.update on the estimates in x; the new state."""
    flange = max(x[X_EST_FF], x[X_EST_FR])
    winding = max(x[X_EST_WF], x[X_EST_WR])
    state = x[X_SAFETY]
    if state == SAFETY_RUN:
        if flange >= p[P_FLANGE_STOP]:
            x[X_SAFETY] = SAFETY_STOPPING
            x[X_SAFETY_REASON] = STOP_FLANGE
        elif (
            winding >= p[P_WIND_STOP]
            or not math.isfinite(x[X_EST_WF])
            or not math.isfinite(x[X_EST_WR])
        ):
            x[X_SAFETY] = SAFETY_STOPPING
            x[X_SAFETY_REASON] = STOP_WINDING
    elif state == SAFETY_STOPPING:
        if clamped:
            x[X_SAFETY] = SAFETY_HOLDING
    elif flange <= p[P_FLANGE_RESUME] and winding <= p[P_WIND_RESUME]:
        x[X_SAFETY] = SAFETY_RUN
    return x[X_SAFETY]


# ----------------------------------------------------------------------------- controller
def previewed_slope(p, x, line, nspan, pos, speed, slope):
    """linewalk.control.controller.previewed: the slope of the coming step if steeper."""
    if slope >= 0.0:
        return slope
    ahead = min(pos + 0.5 * max(speed, 0.0) * p[P_H], p[P_TOTAL_M])
    ahead_slope = geometry_kept(x, line, nspan, max(ahead, 0.0))[2]
    if ahead_slope < slope - 1e-3:
        return ahead_slope
    return slope


def paper_target_a(p, x, speed, wf, wr, demand, hard, mpp):
    """PaperPolicy.front_target_a: (front target [A], binding)."""
    spinning = speed > 0.0
    if demand <= 0.0:
        return 0.0, B_NONE
    share_mpp = min(front_force_for_current_n(p, mpp, spinning) / demand, 1.0)
    share_hard = min(front_force_for_current_n(p, hard, spinning) / demand, 1.0)
    difference = wf - wr
    if abs(difference) > p[P_PA_LIMIT]:
        x[X_PP_BALANCING] = 1.0
    elif abs(difference) <= p[P_PA_RELEASE]:
        x[X_PP_BALANCING] = 0.0
    step = p[P_PA_RATE] * p[P_H]
    if math.isnan(x[X_PP_SHARE]):
        x[X_PP_SHARE] = share_mpp
    if x[X_PP_BALANCING] == 0.0:
        if x[X_PP_SHARE] > share_mpp:
            x[X_PP_SHARE] = max(x[X_PP_SHARE] - step, share_mpp)
        else:
            x[X_PP_SHARE] = min(x[X_PP_SHARE] + step, share_mpp)
        x[X_PP_SHARE] = min(x[X_PP_SHARE], share_hard)
        return front_current_for_force_a(p, x[X_PP_SHARE] * demand, spinning), B_NONE
    x[X_PP_SHARE] += step if difference < 0.0 else -step
    x[X_PP_SHARE] = min(max(x[X_PP_SHARE], 0.0), share_hard)
    target = front_current_for_force_a(p, x[X_PP_SHARE] * demand, spinning)
    return target, B_TEMPERATURE_DIFFERENCE


def disturbance_n(p, x, clamped, speed, slope, wr):
    """MissionController._disturbance_n."""
    had = x[X_LB_SET] != 0.0
    x[X_LB_SET] = 0.0
    if not had or clamped:
        x[X_DIST] = 0.0
        return 0.0
    if abs(slope - x[X_LB_SLOPE]) > DISTURBANCE_SLOPE_STEP_RAD:
        return x[X_DIST]
    v_prev = x[X_LB_V]
    v_mid = 0.5 * (v_prev + speed)
    braking = model_braking_force_n(p, x[X_LB_I], x[X_LB_U], v_mid, wr)
    mass = p[P_M_EFF]
    expected = (-required_force_n(p, x[X_LB_SLOPE], v_mid) - braking) / mass
    measured = (speed - v_prev) / p[P_H]
    missed = mass * (measured - expected)
    if math.isfinite(missed):
        x[X_DIST] += DISTURBANCE_GAIN * (missed - x[X_DIST])
    return x[X_DIST]


def controller_step(p, x, line, nspan, pos, speed, slope_measured, clamped, rated_f, rated_r):
    """MissionController.step: (mode, front current, duty, speed setpoint, binding, slope
    braked for)."""
    state = safety_update(p, x, clamped)
    slope = previewed_slope(p, x, line, nspan, pos, speed, slope_measured)
    lb_set, lb_v, lb_slope = x[X_LB_SET], x[X_LB_V], x[X_LB_SLOPE]
    lb_i, lb_u = x[X_LB_I], x[X_LB_U]
    x[X_LB_SET] = 0.0
    if state == SAFETY_STOPPING:
        x[X_BRAKING] = 0.0
        if clamped or abs(speed) <= CLAMP_SPEED_FRACTION * p[P_CLAMP_V]:
            return MODE_HOLD, 0.0, 0.0, 0.0, B_THERMAL_STOP, slope
        return MODE_SERVO, 0.0, 0.0, 0.0, B_THERMAL_STOP, slope
    if state == SAFETY_HOLDING:
        return MODE_HOLD, 0.0, 0.0, 0.0, B_THERMAL_STOP, slope
    reference = reference_speed(p, slope)
    if p[P_STRATEGY] == STRATEGY_SERVO:
        return MODE_SERVO, 0.0, 0.0, reference, B_NONE, slope
    demand = braking_demand_n(p, slope, speed, reference)
    need = -required_force_n(p, slope, reference)
    friction = friction_force_n(p)
    slow = clamped or speed < SERVO_START_FRACTION * reference
    if x[X_BRAKING] != 0.0 and need < friction + BRAKE_EXIT_MARGIN_N:
        x[X_BRAKING] = 0.0
    elif x[X_BRAKING] == 0.0 and need > friction + BRAKE_ENTER_MARGIN_N:
        x[X_BRAKING] = 1.0
        x[X_STARTING] = 1.0 if slow else 0.0
        x[X_PP_BALANCING] = 0.0
        x[X_PP_SHARE] = math.nan
    if x[X_BRAKING] != 0.0 and slow and (x[X_STARTING] != 0.0 or clamped or speed <= p[P_CLAMP_V]):
        x[X_STARTING] = 1.0
        return MODE_SERVO, 0.0, 0.0, reference, B_SERVO_START, slope
    x[X_STARTING] = 0.0
    if x[X_BRAKING] == 0.0:
        return MODE_SERVO, 0.0, 0.0, reference, B_NONE, slope
    x[X_LB_SET], x[X_LB_V], x[X_LB_SLOPE], x[X_LB_I], x[X_LB_U] = lb_set, lb_v, lb_slope, lb_i, lb_u
    demand += disturbance_n(p, x, clamped, speed, slope, x[X_EST_WR])
    wf, wr = x[X_EST_WF], x[X_EST_WR]
    hard, mpp = front_limits_a(p, rated_f, speed, wf)
    if p[P_STRATEGY] == STRATEGY_PAPER:
        target, reason = paper_target_a(p, x, speed, wf, wr, demand, hard, mpp)
    else:
        target, reason = mpp, B_NONE
    v_alloc = max(speed, reference)
    i1, duty, _, binding = allocate(p, rated_f, rated_r, demand, target, v_alloc, wf, wr)
    if binding == B_NONE:
        binding = reason
    if binding == B_CAPACITY_SHORTFALL and speed <= reference:
        binding = B_ACCELERATING
    x[X_LB_SET], x[X_LB_V], x[X_LB_SLOPE], x[X_LB_I], x[X_LB_U] = 1.0, speed, slope, i1, duty
    return MODE_BRAKE, i1, duty, 0.0, binding, slope
