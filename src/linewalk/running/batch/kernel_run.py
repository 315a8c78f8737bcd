"""The kernel's run of one scenario (the simulator's loop: step, books, truth watch, endings)
and of many (``numba.prange`` over the scenarios). Plain Python over arrays: :mod:`.generate`
compiles it."""

from __future__ import annotations

import math

from linewalk.control.safety.supervisor_records import braking_short
from linewalk.running.batch.kernel_control import estimate
from linewalk.running.batch.kernel_loop import STALL_ABORT_S, emit, env_index_from, supervised_step
from linewalk.running.batch.kernel_plant import plant_step
from linewalk.running.batch.layout import (
    E_SIZE,
    EV_BATTERY_EMPTY,
    EV_BATTERY_FULL,
    EV_BRAKING_CAPACITY_SHORTFALL,
    EV_DRIVE_CAPACITY_SHORTFALL,
    EV_ENCODER_LIMIT_EXCEEDED,
    EV_MISSION_COMPLETE,
    EV_OVERSPEED,
    EV_STALLED,
    EV_THERMAL_RESUME,
    EV_THERMAL_RUNAWAY,
    EV_THERMAL_STOP,
    EV_TIMEOUT,
    EV_WINDING_LIMIT_EXCEEDED,
    MODE_BRAKE,
    MODE_HOLD,
    P_AMBIENT,
    P_B_SOCMAX,
    P_B_SOCMIN,
    P_BUDGET,
    P_ENC_MAX,
    P_F_TWMAX,
    P_H,
    P_MAX_STEPS,
    P_MAX_V,
    P_MS_WINDOW,
    P_R_TWMAX,
    P_RUNAWAY_F,
    P_RUNAWAY_R,
    P_SP_TOL,
    P_TOTAL_M,
    P_ZR_HANDBACK,
    S_MAX_DIFF,
    S_PEAK_TSF,
    S_PEAK_TSR,
    S_PEAK_TWF,
    S_PEAK_TWR,
    S_RECOVERED,
    S_TIME,
    SAFETY_RUN,
    STATUS_BUDGET,
    STATUS_ENDED,
    STATUS_EVENTS,
    STATUS_NOT_FINITE,
    STATUS_RESISTOR,
    STATUS_RUNNING,
    V_BRAKING,
    V_SPEED,
    X_CLAMPED,
    X_DRIVE_LIMITED,
    X_E_DRIVE,
    X_E_ENCF,
    X_E_ENCR,
    X_E_FULL,
    X_E_OVER,
    X_E_RUNF,
    X_E_RUNR,
    X_E_SHORT,
    X_E_TWF,
    X_E_TWR,
    X_ENV_K,
    X_EST_WF,
    X_EST_WR,
    X_GEO_SPAN,
    X_LAST_IF,
    X_LAST_IR,
    X_LAST_MODE,
    X_LAST_RMSF,
    X_LAST_RMSR,
    X_LAST_SPAN,
    X_MAX_DIFF,
    X_MS_F,
    X_MS_R,
    X_PEAK_TBR,
    X_PEAK_TSF,
    X_PEAK_TSR,
    X_PEAK_TWF,
    X_PEAK_TWR,
    X_POS,
    X_RECOVERED,
    X_SAFETY,
    X_SAMPF,
    X_SAMPR,
    X_SOC,
    X_STALL_S,
    X_STATUS,
    X_STEPS,
    X_T,
    X_TBR,
    X_TSF,
    X_TSR,
    X_TW_BRAKING_STEPS,
    X_TW_SAFETY_PREV,
    X_TW_VPREV,
    X_TWF,
    X_TWR,
    X_V,
)
from linewalk.running.batch.line_kernel import forget_geometry

try:
    from numba import prange
except ImportError:  # the kernel as plain Python (slow), where numba is not installed
    prange = range  # type: ignore[misc]

#: a trace row: the signals kept per step on request
T_TIME = 0
T_POS = 1
T_SPEED = 2
T_TWF = 3
T_TWR = 4
T_TSF = 5
T_TSR = 6
T_SOC = 7
T_MODE = 8
T_EST_WF = 9
T_EST_WR = 10
T_SIZE = 11


def edge(x, ev, slot, active, t, pos, span, code):
    """EventLog.edge: an event on the rising edge of ``active``."""
    if active and x[slot] == 0.0:
        emit(x, ev, t, code, pos, span)
    x[slot] = 1.0 if active else 0.0


def book_row(x, s, tr, row, dt):
    """The recorder's row: peaks over the run and per span (by the span where the robot is),
    the time in the span, the trace if kept."""
    twf, twr, tsf, tsr = x[X_TWF], x[X_TWR], x[X_TSF], x[X_TSR]
    diff = abs(twf - twr)
    x[X_PEAK_TWF] = max(x[X_PEAK_TWF], twf)
    x[X_PEAK_TWR] = max(x[X_PEAK_TWR], twr)
    x[X_PEAK_TSF] = max(x[X_PEAK_TSF], tsf)
    x[X_PEAK_TSR] = max(x[X_PEAK_TSR], tsr)
    x[X_MAX_DIFF] = max(x[X_MAX_DIFF], diff)
    x[X_PEAK_TBR] = max(x[X_PEAK_TBR], x[X_TBR])
    k = int(x[X_GEO_SPAN])
    s[k, S_PEAK_TWF] = max(s[k, S_PEAK_TWF], twf)
    s[k, S_PEAK_TWR] = max(s[k, S_PEAK_TWR], twr)
    s[k, S_PEAK_TSF] = max(s[k, S_PEAK_TSF], tsf)
    s[k, S_PEAK_TSR] = max(s[k, S_PEAK_TSR], tsr)
    s[k, S_MAX_DIFF] = max(s[k, S_MAX_DIFF], diff)
    s[k, S_TIME] += dt
    if row < tr.shape[0]:
        tr[row, T_TIME] = x[X_T]
        tr[row, T_POS] = x[X_POS]
        tr[row, T_SPEED] = x[X_V]
        tr[row, T_TWF] = twf
        tr[row, T_TWR] = twr
        tr[row, T_TSF] = tsf
        tr[row, T_TSR] = tsr
        tr[row, T_SOC] = x[X_SOC]
        tr[row, T_MODE] = x[X_LAST_MODE]
        tr[row, T_EST_WF] = x[X_EST_WF]
        tr[row, T_EST_WR] = x[X_EST_WR]


def watch_plant(p, x, env, nseg, ev, t, mode, span):
    """TruthWatch.plant: the rising edges of what the plant did that it should not."""
    pos = x[X_POS]
    v = x[X_V]
    k = env_index_from(env, nseg, pos, int(x[X_ENV_K]))
    x[X_ENV_K] = k
    x[X_TW_BRAKING_STEPS] = x[X_TW_BRAKING_STEPS] + 1.0 if mode == MODE_BRAKE else 0.0
    short = env[k, V_BRAKING] != 0.0 and braking_short(
        v, x[X_TW_VPREV], env[k, V_SPEED], p[P_SP_TOL], x[X_TW_BRAKING_STEPS]
    )
    x[X_TW_VPREV] = v
    edge(x, ev, X_E_SHORT, short, t, pos, span, EV_BRAKING_CAPACITY_SHORTFALL)
    edge(x, ev, X_E_DRIVE, x[X_DRIVE_LIMITED] != 0.0, t, pos, span, EV_DRIVE_CAPACITY_SHORTFALL)
    edge(x, ev, X_E_OVER, v > p[P_MAX_V], t, pos, span, EV_OVERSPEED)
    w = p[P_MS_WINDOW]
    edge(x, ev, X_E_TWF, x[X_TWF] > p[P_F_TWMAX], t, pos, span, EV_WINDING_LIMIT_EXCEEDED)
    edge(x, ev, X_E_ENCF, x[X_TSF] > p[P_ENC_MAX], t, pos, span, EV_ENCODER_LIMIT_EXCEEDED)
    x[X_MS_F] = w * x[X_MS_F] + (1.0 - w) * x[X_LAST_RMSF] * x[X_LAST_RMSF]
    edge(x, ev, X_E_RUNF, math.sqrt(x[X_MS_F]) > p[P_RUNAWAY_F], t, pos, span, EV_THERMAL_RUNAWAY)
    edge(x, ev, X_E_TWR, x[X_TWR] > p[P_R_TWMAX], t, pos, span, EV_WINDING_LIMIT_EXCEEDED)
    edge(x, ev, X_E_ENCR, x[X_TSR] > p[P_ENC_MAX], t, pos, span, EV_ENCODER_LIMIT_EXCEEDED)
    x[X_MS_R] = w * x[X_MS_R] + (1.0 - w) * x[X_LAST_RMSR] * x[X_LAST_RMSR]
    edge(x, ev, X_E_RUNR, math.sqrt(x[X_MS_R]) > p[P_RUNAWAY_R], t, pos, span, EV_THERMAL_RUNAWAY)
    edge(x, ev, X_E_FULL, x[X_SOC] >= p[P_B_SOCMAX], t, pos, span, EV_BATTERY_FULL)


def run_one(p, x, line, nspan, env, nseg, noise, s, ev, tr, fl):  # noqa: C901 (the kernel's copy of the step: issue 21 item 4 replaces it)
    """One scenario from its initial state in x to its end (or its hand-back, X_STATUS)."""
    h = p[P_H]
    forget_geometry(x)
    estimate(p, x, MODE_HOLD, 0.0, x[X_SAMPF], x[X_SAMPR], x[X_V], 0.0, 0.0, p[P_AMBIENT])
    book_row(x, s, tr, 0, 0.0)
    budget = int(p[P_BUDGET])
    for n in range(budget):
        t = x[X_T]
        mode, front_a, duty, vset = supervised_step(p, x, line, nspan, env, nseg, ev, t)
        if x[X_STATUS] != STATUS_RUNNING:
            return
        span, recovered, fed = plant_step(
            p, x, line, nspan, noise, fl, t, h, mode, front_a, duty, vset
        )
        if not fed:
            x[X_STATUS] = STATUS_BUDGET
            return
        t_new = t + h
        x[X_T] = t_new
        x[X_STEPS] = n + 1
        estimate(
            p,
            x,
            mode,
            duty,
            x[X_SAMPF],
            x[X_SAMPR],
            x[X_V],
            x[X_LAST_IF],
            x[X_LAST_IR],
            p[P_AMBIENT],
        )
        for i in range(E_SIZE):
            s[span, i] += fl[i]
        s[span, S_RECOVERED] += recovered
        x[X_RECOVERED] += recovered
        pos = x[X_POS]
        safety = x[X_SAFETY]
        if safety != SAFETY_RUN and x[X_TW_SAFETY_PREV] == SAFETY_RUN:
            emit(x, ev, t_new, EV_THERMAL_STOP, pos, span)
        if safety == SAFETY_RUN and x[X_TW_SAFETY_PREV] != SAFETY_RUN:
            emit(x, ev, t_new, EV_THERMAL_RESUME, pos, span)
        x[X_TW_SAFETY_PREV] = safety
        watch_plant(p, x, env, nseg, ev, t_new, mode, span)
        book_row(x, s, tr, n + 1, t_new - t)
        if not (math.isfinite(x[X_TWF]) and math.isfinite(x[X_TWR])):
            x[X_STATUS] = STATUS_NOT_FINITE
            return
        if x[X_TBR] >= p[P_ZR_HANDBACK]:  # the supervisor's resistor guard is not in the kernel
            x[X_STATUS] = STATUS_RESISTOR
            return
        if x[X_SOC] <= p[P_B_SOCMIN]:
            emit(x, ev, t_new, EV_BATTERY_EMPTY, pos, span)
            x[X_STATUS] = STATUS_ENDED
        else:
            still = x[X_V] <= 0.0 and x[X_CLAMPED] == 0.0
            x[X_STALL_S] = x[X_STALL_S] + h if still else 0.0
            if x[X_STALL_S] >= STALL_ABORT_S:
                emit(x, ev, t_new, EV_STALLED, pos, span)
                x[X_STATUS] = STATUS_ENDED
            elif pos >= p[P_TOTAL_M] - 1e-6:
                emit(x, ev, t_new, EV_MISSION_COMPLETE, pos, span)
                x[X_STATUS] = STATUS_ENDED
        if x[X_STATUS] != STATUS_RUNNING:
            if x[X_STATUS] == STATUS_EVENTS:
                return
            x[X_STATUS] = STATUS_ENDED
            return
    if budget >= int(p[P_MAX_STEPS]):
        emit(x, ev, x[X_T], EV_TIMEOUT, x[X_POS], x[X_LAST_SPAN])
        if x[X_STATUS] == STATUS_RUNNING:
            x[X_STATUS] = STATUS_ENDED
    else:
        x[X_STATUS] = STATUS_BUDGET


def run_all(P, X, lines, line_of, nspans, envs, nsegs, noises, noise_of, S, EV, TR, FL):
    """Every scenario, in parallel over the machine's cores (numba.prange)."""
    for j in prange(P.shape[0]):
        li = line_of[j]
        run_one(
            P[j],
            X[j],
            lines[li],
            nspans[li],
            envs[j],
            nsegs[j],
            noises[noise_of[j]],
            S[j],
            EV[j],
            TR[j],
            FL[j],
        )
