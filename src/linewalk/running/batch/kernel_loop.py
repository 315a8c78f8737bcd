"""The kernel's closed loop on one scenario and over many: the supervisor's guard
(:class:`linewalk.control.safety.supervisor.Supervisor`: speed envelope with above-rating and
powered braking, planned and unplanned), the supervised step, the simulator's truth watch,
endings and books (:func:`linewalk.running.sim.simulator.simulate`), in the same order. Plain Python
over arrays: :mod:`.generate` compiles it, :func:`run_all` with ``numba.prange`` over the
scenarios.

What the kernel does not do it detects and hands back (``X_STATUS``): a supervisor halt
(``cannot_proceed`` by the watchdog, the battery reserve), a run longer than its step budget,
more events than its buffer, a temperature that is not finite. Stretches beyond the robot
(``cannot_proceed`` before departure) are found before the run (:mod:`.pack`)."""

from __future__ import annotations

import math

from linewalk.control.safety.supervisor_records import braking_short
from linewalk.core.models.battery import energy_between_j
from linewalk.running.batch.kernel_control import (
    allocate,
    braking_demand_n,
    controller_step,
    previewed_slope,
)
from linewalk.running.batch.layout import (
    B_ABOVE_RATING,
    B_ACCELERATING,
    B_CAPACITY_SHORTFALL,
    B_POWERED_BRAKING,
    B_THERMAL_STOP,
    EV_ABOVE_RATING,
    EV_BATTERY_EMPTY,
    EV_BRAKING_CAPACITY_SHORTFALL,
    EV_ENCODER_LIMIT_EXCEEDED,
    EV_OVERSPEED,
    EV_POWERED_BRAKING,
    EV_STALLED,
    EV_THERMAL_RUNAWAY,
    EV_THERMAL_STOP,
    EV_WINDING_LIMIT_EXCEEDED,
    EVENT_VALUES,
    MODE_BRAKE,
    MODE_HOLD,
    MODE_SERVO,
    P_AUX_W,
    P_B_CAP,
    P_B_CELLS,
    P_B_SOCMIN,
    P_B_VE,
    P_B_VF,
    P_H,
    P_MAX_V,
    P_RATED_F,
    P_RATED_R,
    P_SP_BOUND_MARGIN,
    P_SP_PREVIEW,
    P_SP_PREVIEW_HEAT,
    P_SP_PROGRESS,
    P_SP_RES_FACTOR,
    P_SP_RES_HOLD,
    P_SP_STALL,
    P_SP_STOP_PROGRESS,
    P_SP_TOL,
    P_SP_UNPL_HOLD,
    SAFETY_RUN,
    STATUS_BATTERY_RESERVE,
    STATUS_EVENTS,
    STATUS_HALT,
    V_BRAKING,
    V_END,
    V_MEANS,
    V_POWERED_FROM,
    V_RETURN_J,
    V_SPAN,
    V_SPEED,
    V_START,
    V_UNPOWERED_MEANS,
    X_BOUND,
    X_BRAKING_STEPS,
    X_CLAMPED,
    X_E_ENCF,
    X_E_RUNF,
    X_E_TWF,
    X_ENV_K,
    X_ESC,
    X_EST_WF,
    X_EST_WR,
    X_FLANGE_F,
    X_FLANGE_R,
    X_GEO_SLOPE,
    X_GEO_SPAN,
    X_HELD_BOUND,
    X_LB_I,
    X_LB_SET,
    X_LB_SLOPE,
    X_LB_U,
    X_LB_V,
    X_MS_F,
    X_MS_R,
    X_N_EVENTS,
    X_POS,
    X_SAFETY,
    X_SAFETY_REASON,
    X_SOC,
    X_SPEED_PREV,
    X_STALL_S,
    X_STATUS,
    X_THERMAL_PREV,
    X_TSF,
    X_TSR,
    X_TWF,
    X_TWR,
    X_UNPL,
    X_UNPL_UNTIL,
    X_V,
    X_W_FURTHEST,
    X_W_LAST_FULL,
    X_W_LAST_STOP,
    X_W_RUNNING,
    X_W_THERMAL,
)
from linewalk.running.batch.line_kernel import bisect_right_column

#: the envelope's means (linewalk.control.safety.envelope.Means)
MEANS_ABOVE_RATING = 1
MEANS_POWERED_BRAKING = 2
#: linewalk.control.safety.supervisor_records.CLAMP_SPEED_FRACTION is for halts (not in the kernel)
#: the simulator's STALL_ABORT_S
STALL_ABORT_S = 120.0


def env_index(env, nseg, position):
    """EnvelopeMap.index_at."""
    return min(max(bisect_right_column(env, nseg, V_START, position) - 1, 0), nseg - 1)


def env_index_from(env, nseg, position, hint):
    """:func:`env_index` searched forward from segment ``hint`` (the robot only moves on: the
    segment of the last step or the next few); the binary search where the position lies
    before the hint. The same segment as :func:`env_index`."""
    k = hint
    if k < 0 or k >= nseg or not position >= env[k, V_START]:
        return env_index(env, nseg, position)
    while k + 1 < nseg and env[k + 1, V_START] <= position:
        k += 1
    return k


def means_at(env, k, winding_c):
    """EnvelopeMap.means_at (a NaN ``winding_c``: the limit's means)."""
    limit = env[k, V_MEANS]
    if limit == MEANS_POWERED_BRAKING and winding_c < env[k, V_POWERED_FROM]:
        return env[k, V_UNPOWERED_MEANS]
    return limit


def env_worst(env, nseg, a, from_m, to_m, winding_c):
    """EnvelopeMap.worst with the windings at most ``winding_c``: (the most demanding means on
    [from_m, to_m], its first segment), ``a`` the segment of from_m."""
    b = env_index_from(env, nseg, max(to_m, from_m), a)
    top = means_at(env, a, winding_c)
    at = a
    for k in range(a + 1, b + 1):
        m = means_at(env, k, winding_c)
        if m > top:
            top = m
            at = k
    return top, at


def winding_bound(p, x):
    """supervisor_records.winding_bound_c, the flanges as the estimator last read them."""
    wf = x[X_EST_WF]
    wr = x[X_EST_WR]
    if not (math.isfinite(wf) and math.isfinite(wr)):
        return math.nan
    heat = p[P_SP_PREVIEW_HEAT]
    bound = max(wf, wr) + p[P_SP_BOUND_MARGIN] + heat
    for reading in (x[X_FLANGE_F], x[X_FLANGE_R]):
        if math.isfinite(reading):
            bound = max(bound, reading + heat)
    return bound


def scheduled_bound(p, x, env, nseg, k, pos, ahead):
    """Supervisor._scheduled_bound (into x, the held bound too)."""
    bound = winding_bound(p, x)
    limit, _ = env_worst(env, nseg, k, pos, ahead, math.nan)
    held = x[X_HELD_BOUND] if limit >= MEANS_POWERED_BRAKING else math.nan
    if held > bound:
        bound = held
    x[X_HELD_BOUND] = bound if limit >= MEANS_POWERED_BRAKING else math.nan
    x[X_BOUND] = bound
    return bound


def return_energy_j(env, k, position):
    """EnvelopeMap.return_energy_at_j, ``k`` the segment of the position."""
    before = 0.0
    if k > 0 and env[k - 1, V_SPAN] == env[k, V_SPAN]:
        before = env[k - 1, V_RETURN_J]
    start = env[k, V_START]
    end = env[k, V_END]
    frac = min(max((position - start) / (end - start), 0.0), 1.0) if end > start else 1.0
    return before + frac * (env[k, V_RETURN_J] - before)


def emit(x, ev, t, code, position, span):  # noqa: C901 (the kernel's copy of the step: issue 21 item 4 replaces it)
    n = int(x[X_N_EVENTS])
    if n >= ev.shape[0]:
        x[X_STATUS] = STATUS_EVENTS
        return
    ev[n, 0] = t
    ev[n, 1] = code
    ev[n, 2] = position
    ev[n, 3] = span
    # what the event's detail needs, from the state as it is now (batch.engine writes the
    # text): a motor's limit keeps both motors' values and the front's edge flag, not yet
    # raised when the front's event is emitted (its edge is watched before the rear's)
    a = b = c = 0.0
    if code == EV_OVERSPEED:
        a = x[X_V]
    elif code == EV_BRAKING_CAPACITY_SHORTFALL:
        a, b = x[X_GEO_SLOPE], x[X_V]
    elif code == EV_WINDING_LIMIT_EXCEEDED:
        a, b, c = x[X_TWF], x[X_TWR], x[X_E_TWF]
    elif code == EV_ENCODER_LIMIT_EXCEEDED:
        a, b, c = x[X_TSF], x[X_TSR], x[X_E_ENCF]
    elif code == EV_THERMAL_RUNAWAY:
        a, b, c = x[X_MS_F], x[X_MS_R], x[X_E_RUNF]
    elif code == EV_BATTERY_EMPTY:
        a = x[X_SOC]
    elif code == EV_STALLED:
        a = x[X_STALL_S]
    elif code == EV_THERMAL_STOP:
        a = x[X_SAFETY_REASON]
    elif code in (EV_POWERED_BRAKING, EV_ABOVE_RATING):
        a, b, c = x[X_V], x[X_BOUND], x[X_UNPL]
    ev[n, EVENT_VALUES] = a
    ev[n, EVENT_VALUES + 1] = b
    ev[n, EVENT_VALUES + 2] = c
    x[X_N_EVENTS] = n + 1


def watchdog(p, x, pos, mode, clamped, thermal):
    """Supervisor._watchdog: True where it would halt the robot."""
    why = False
    if pos >= x[X_W_FURTHEST] + p[P_SP_PROGRESS]:
        x[X_W_FURTHEST] = pos
        x[X_W_RUNNING] = 0.0
    elif thermal == SAFETY_RUN and mode != MODE_HOLD and not clamped:
        x[X_W_RUNNING] += p[P_H]
        if x[X_W_RUNNING] >= p[P_SP_STALL]:
            why = True
    if thermal != SAFETY_RUN and x[X_W_THERMAL] == SAFETY_RUN:
        if (
            x[X_W_LAST_FULL] != 0.0
            and math.isfinite(x[X_W_LAST_STOP])
            and pos - x[X_W_LAST_STOP] < p[P_SP_STOP_PROGRESS]
        ):
            why = True
        x[X_W_LAST_STOP] = pos
    x[X_W_THERMAL] = thermal
    return why


def unplanned_needed(p, x, env, k, t, speed, mode):
    """Supervisor._unplanned_needed."""
    v = max(speed, 0.0)
    reference = env[k, V_SPEED]
    if x[X_UNPL] != 0.0:
        return t < x[X_UNPL_UNTIL] or v > reference * (1.0 + 0.5 * p[P_SP_TOL])
    if mode != MODE_BRAKE or env[k, V_BRAKING] == 0.0:
        return False
    too_fast = braking_short(v, x[X_SPEED_PREV], reference, p[P_SP_TOL], x[X_BRAKING_STEPS])
    if too_fast or v > 0.95 * p[P_MAX_V]:
        x[X_UNPL_UNTIL] = t + p[P_SP_UNPL_HOLD]
        return True
    return False


def guard(p, x, line, nspan, env, nseg, ev, t, speed, slope_m, clamped, command, thermal):  # noqa: C901 (the kernel's copy of the step: issue 21 item 4 replaces it)
    """Supervisor._guard: (mode, front current, duty, setpoint, binding, replaced)."""
    mode, front_a, duty, vset, binding = command
    pos = x[X_POS]
    v = max(speed, 0.0)
    if watchdog(p, x, pos, mode, clamped, thermal):
        x[X_STATUS] = STATUS_HALT
        return mode, front_a, duty, vset, binding, False
    k = env_index_from(env, nseg, pos, int(x[X_ENV_K]))
    x[X_ENV_K] = k
    left = energy_between_j(p[P_B_SOCMIN], x[X_SOC], p[P_B_CAP], p[P_B_CELLS], p[P_B_VE], p[P_B_VF])
    need = p[P_SP_RES_FACTOR] * return_energy_j(env, k, pos) + p[P_AUX_W] * p[P_SP_RES_HOLD]
    if left <= need:
        x[X_STATUS] = STATUS_BATTERY_RESERVE
        return mode, front_a, duty, vset, binding, False
    if thermal != SAFETY_RUN or binding == B_THERMAL_STOP:
        x[X_ESC] = 0.0
        x[X_UNPL] = 0.0
        return mode, front_a, duty, vset, binding, False
    ref_k = env[k, V_SPEED]
    ahead = pos + max(v, ref_k) * p[P_SP_PREVIEW]
    bound = scheduled_bound(p, x, env, nseg, k, pos, ahead)
    worst, j = env_worst(env, nseg, k, pos, ahead, bound)
    reference = min(ref_k, env[j, V_SPEED])
    level = 0.0
    if worst >= MEANS_POWERED_BRAKING or unplanned_needed(p, x, env, k, t, speed, mode):
        level = MEANS_POWERED_BRAKING
    elif worst == MEANS_ABOVE_RATING:
        level = MEANS_ABOVE_RATING
    unplanned = 1.0 if (level == MEANS_POWERED_BRAKING and worst < MEANS_POWERED_BRAKING) else 0.0
    if level != x[X_ESC] or unplanned != x[X_UNPL]:
        x[X_ESC] = level
        x[X_UNPL] = unplanned
        if level == MEANS_POWERED_BRAKING:
            emit(x, ev, t, EV_POWERED_BRAKING, pos, x[X_GEO_SPAN])
        elif level == MEANS_ABOVE_RATING:
            emit(x, ev, t, EV_ABOVE_RATING, pos, x[X_GEO_SPAN])
    if level == MEANS_POWERED_BRAKING:
        return MODE_SERVO, 0.0, 0.0, reference, B_POWERED_BRAKING, True
    if (
        level == MEANS_ABOVE_RATING
        and mode == MODE_BRAKE
        and (binding in (B_CAPACITY_SHORTFALL, B_ACCELERATING))
    ):
        slope = previewed_slope(p, x, line, nspan, pos, speed, slope_m)
        demand = braking_demand_n(p, slope, v, reference)
        i1, u, _, _ = allocate(
            p, math.inf, math.inf, demand, front_a, max(v, reference), x[X_EST_WF], x[X_EST_WR]
        )
        return MODE_BRAKE, i1, u, 0.0, B_ABOVE_RATING, True
    return mode, front_a, duty, vset, binding, False


def supervised_step(p, x, line, nspan, env, nseg, ev, t):
    """Supervised.step: the command applied over the coming step (mode, I1, u, setpoint)."""
    speed = x[X_V]
    slope_m = x[X_GEO_SLOPE]
    clamped = x[X_CLAMPED] != 0.0
    m, fa, u, vs, b, _ = controller_step(
        p, x, line, nspan, x[X_POS], speed, slope_m, clamped, p[P_RATED_F], p[P_RATED_R]
    )
    thermal = x[X_SAFETY]
    if thermal == SAFETY_RUN and x[X_THERMAL_PREV] != SAFETY_RUN:
        x[X_W_LAST_FULL] = 1.0  # a stop ends only by the hysteresis here ("cooled")
    x[X_THERMAL_PREV] = thermal
    mode, front_a, duty, vset, _, replaced = guard(
        p, x, line, nspan, env, nseg, ev, t, speed, slope_m, clamped, (m, fa, u, vs, b), thermal
    )
    x[X_SPEED_PREV] = max(speed, 0.0)
    x[X_BRAKING_STEPS] = x[X_BRAKING_STEPS] + 1.0 if mode == MODE_BRAKE else 0.0
    if replaced:  # MissionController.applied
        if mode != MODE_BRAKE:
            x[X_LB_SET] = 0.0
        else:
            if x[X_LB_SET] == 0.0:
                x[X_LB_V] = 0.0
                x[X_LB_SLOPE] = 0.0
            x[X_LB_SET] = 1.0
            x[X_LB_I] = front_a
            x[X_LB_U] = duty
    return mode, front_a, duty, vset
