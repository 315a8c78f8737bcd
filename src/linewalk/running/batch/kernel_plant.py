"""The kernel's plant: :meth:`linewalk.running.plant.simulated.SimulatedPlant.step` on one scenario's
rows — hold, exact braked motion, servo drive, battery, both thermal networks and the flange
sensors — through the models' functions and the plant's own motion functions
(:mod:`linewalk.running.plant.motion`), the same steps in the same order. Plain Python over arrays:
:mod:`.generate` compiles it.

``flows`` receives the step's energy terms (``E_`` columns); ``noise`` is the scenario's
stream of flange-sensor noise draws (the plant's ``random.Random(seed).gauss`` in its order)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from linewalk.core.models.battery import (
    charge_acceptance_power_w,
)
from linewalk.core.models.channels import (
    charge_limited_current_a,
    chopper_waveform,
    front_current_limit_a,
)
from linewalk.core.models.gearhead import braking_force_n
from linewalk.core.models.robot import normal_loads_n, rolling_resistance_n
from linewalk.core.units import GRAVITY_M_PER_S2
from linewalk.running.batch.kernel_books import battery, battery_ocv, heat, sensors
from linewalk.running.batch.kernel_braking import (
    force_per_shaft,
    front_unit,
    r_front,
    r_rear,
    rear_unit,
)
from linewalk.running.batch.layout import (
    E_AMPLIFIER_LOSS,
    E_BRAKE_RESISTOR,
    E_CLAMP_J,
    E_CONVERTER_LOSS,
    E_COPPER_FRONT,
    E_COPPER_REAR,
    E_DRAG_J,
    E_GEAR_LOSS,
    E_KINETIC_RELEASED,
    E_NO_LOAD_LOSS,
    E_POTENTIAL_GAINED,
    E_POTENTIAL_RELEASED,
    E_ROLLING_J,
    E_SIZE,
    E_SNUBBER,
    E_WIRE_STORED,
    MODE_HOLD,
    MODE_SERVO,
    P_A_EFF,
    P_A_IMAX,
    P_A_REGEN,
    P_A_TAU,
    P_AUX_W,
    P_B_ICHG,
    P_B_RS,
    P_B_SOCMAX,
    P_C_EFF,
    P_C_IMAX,
    P_C_RC,
    P_C_VD,
    P_CLAMP_V,
    P_COM_BELOW,
    P_F_K,
    P_F_TF,
    P_G_BACK,
    P_G_EFF,
    P_G_RATIO,
    P_K_DRAG,
    P_M_EFF,
    P_MASS,
    P_R_K,
    P_R_L,
    P_R_TF,
    P_ROLLING,
    P_TOTAL_M,
    P_W_PER_V,
    P_WHEEL_R,
    P_WHEELBASE,
    P_Z_FPWM,
    P_Z_MAXDUTY,
    P_Z_R,
    X_CLAMPED,
    X_DRIVE_LIMITED,
    X_GEO_ELEV,
    X_GEO_SLOPE,
    X_GEO_SPAN,
    X_LAST_IF,
    X_LAST_IR,
    X_LAST_MODE,
    X_LAST_RMSF,
    X_LAST_RMSR,
    X_LAST_SPAN,
    X_PENDING_J,
    X_POS,
    X_SOC,
    X_TWF,
    X_TWR,
    X_V,
    X_WIRE_J,
)
from linewalk.running.batch.line_kernel import geometry_kept, wheel_slopes, wire_energy
from linewalk.running.plant.motion import exp_motion, servo_current


class Gear(NamedTuple):
    """What :func:`linewalk.running.plant.motion.servo_current` reads of the gearhead."""

    ratio: float
    efficiency: float
    back_driving_efficiency: float


def charge_limited(p, soc, emf, r_f):
    """SimulatedPlant._charge_limited_current_a."""
    if soc >= p[P_B_SOCMAX]:
        return 0.0
    p_max = charge_acceptance_power_w(battery_ocv(p, soc), p[P_B_ICHG], p[P_B_RS], p[P_AUX_W])
    return charge_limited_current_a(emf, r_f, p[P_C_VD], p[P_C_RC], p[P_C_EFF], p_max)


def brake(p, x, fl, front_a, duty_cmd, v0, slope, r_f, r_r, h):
    """SimulatedPlant._brake: (distance, v1, recovered, I1 mean, I1 rms, I2 mean, I2 rms)."""
    wv = p[P_W_PER_V]
    spinning = v0 > 0.0
    emf0 = p[P_F_K] * wv * max(v0, 0.0)
    limit = front_current_limit_a(emf0, r_f, p[P_B_RS], p[P_C_VD], p[P_C_RC], p[P_C_IMAX])
    limit = min(limit, charge_limited(p, x[X_SOC], emf0, r_f))
    i1 = min(max(front_a, 0.0), limit)
    tf1 = p[P_F_TF] if spinning else 0.0
    tf2 = p[P_R_TF] if spinning else 0.0
    fps = force_per_shaft(p)
    f1 = -braking_force_n(i1, fps, tf1, p[P_F_K])
    duty = min(max(duty_cmd, 0.0), p[P_Z_MAXDUTY])
    loop = r_r + p[P_Z_R]
    wave = chopper_waveform(duty, p[P_R_L] / loop, 1.0 / p[P_Z_FPWM])
    k2 = p[P_R_K]
    peak_per_v = k2 * wv / loop
    c2 = wave.mean_per_peak * peak_per_v
    b2 = braking_force_n(c2, fps, 0.0, k2)
    d2 = braking_force_n(0.0, fps, tf2, k2)
    weight = p[P_MASS] * GRAVITY_M_PER_S2
    rolling = rolling_resistance_n(p[P_ROLLING], weight, slope)
    gravity = weight * math.sin(slope)
    kd = p[P_K_DRAG]
    a0 = (-gravity - rolling + kd * v0 * v0 + f1 - d2) / p[P_M_EFF]
    beta = (2.0 * kd * v0 + b2) / p[P_M_EFF]
    if not spinning and a0 <= 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    tt, distance, v1, int_v2 = exp_motion(v0, a0, beta, h)
    fl[E_ROLLING_J] += rolling * distance
    fl[E_DRAG_J] += 2.0 * kd * v0 * int_v2 - kd * v0 * v0 * distance
    wheel_front_j = -f1 * distance
    shaft_front_j = wheel_front_j * p[P_G_BACK]
    fl[E_GEAR_LOSS] += wheel_front_j - shaft_front_j
    fl[E_NO_LOAD_LOSS] += tf1 * wv * distance
    emf_front_j = p[P_F_K] * i1 * wv * distance
    copper_front_j = r_f * i1 * i1 * tt
    conv_drop_j = (p[P_C_VD] * i1 + p[P_C_RC] * i1 * i1) * tt
    conv_in_j = emf_front_j - copper_front_j - conv_drop_j
    if conv_in_j < 0.0:
        conv_drop_j += conv_in_j
        conv_in_j = 0.0
    conv_out_j = p[P_C_EFF] * conv_in_j
    fl[E_CONVERTER_LOSS] += conv_drop_j + conv_in_j - conv_out_j
    fl[E_COPPER_FRONT] += copper_front_j
    wheel_rear_j = b2 * int_v2 + d2 * distance
    shaft_rear_j = wheel_rear_j * p[P_G_BACK]
    fl[E_GEAR_LOSS] += wheel_rear_j - shaft_rear_j
    fl[E_NO_LOAD_LOSS] += tf2 * wv * distance
    rms_sq_int = wave.rms_sq_per_peak_sq * peak_per_v * peak_per_v * int_v2
    fl[E_COPPER_REAR] += r_r * rms_sq_int
    fl[E_BRAKE_RESISTOR] += p[P_Z_R] * rms_sq_int
    fl[E_SNUBBER] += (
        0.5 * p[P_R_L] * p[P_Z_FPWM] * (wave.turn_off_per_peak * peak_per_v) ** 2 * int_v2
    )
    x[X_PENDING_J] = conv_out_j
    return (
        distance,
        v1,
        conv_out_j,
        i1 * tt / h,
        i1 * math.sqrt(tt / h),
        c2 * distance / h,
        math.sqrt(rms_sq_int / h),
    )


def servo(p, x, fl, vset_cmd, v0, slope, wheel_f, wheel_r, r_f, r_r, h):
    """SimulatedPlant._servo with the amplifiers' own split (the kernel's strategies never
    command one), each wheel on its contact slope (wheel_f, wheel_r): (distance, v1,
    recovered, |I1|, |I2|)."""
    vset = max(vset_cmd, 0.0)
    v_goal = vset + (v0 - vset) * math.exp(-h / p[P_A_TAU])
    v_mid = 0.5 * (v0 + v_goal)
    moving = v_mid > 0.0
    weight = p[P_MASS] * GRAVITY_M_PER_S2
    rolling = rolling_resistance_n(p[P_ROLLING], weight, slope) if moving else 0.0
    gravity = weight * math.sin(slope)
    drag = p[P_K_DRAG] * v_mid * v_mid
    resist = gravity + rolling + drag
    force = p[P_M_EFF] * (v_goal - v0) / h + resist
    normal_front, normal_rear = normal_loads_n(
        p[P_MASS], wheel_f, force - rolling, p[P_WHEELBASE], p[P_COM_BELOW], wheel_r
    )
    share = normal_front / (normal_front + normal_rear)
    v_bus = battery_ocv(p, x[X_SOC])
    gear: Any = Gear(p[P_G_RATIO], p[P_G_EFF], p[P_G_BACK])  # what servo_current reads
    wv = p[P_W_PER_V]
    front = front_unit(p)
    rear = rear_unit(p)
    i_f, force_f = servo_current(
        front, gear, p[P_A_IMAX], p[P_WHEEL_R], wv, r_f, force * share, v_mid, v_bus, moving
    )
    i_r, force_r = servo_current(
        rear, gear, p[P_A_IMAX], p[P_WHEEL_R], wv, r_r, force * (1.0 - share), v_mid, v_bus, moving
    )
    total = force_f + force_r
    accel = (total - resist) / p[P_M_EFF]
    x[X_DRIVE_LIMITED] = 1.0 if (total < force - 1e-9 and accel < 0.0 and vset > 0.0) else 0.0
    v1 = v0 + accel * h
    tt = h
    if v1 < 0.0:
        tt = v0 / -accel if accel < 0.0 else 0.0
        v1 = 0.0
    distance = 0.5 * (v0 + v1) * tt
    fl[E_ROLLING_J] += rolling * distance
    fl[E_DRAG_J] += drag * distance
    electrical_j = 0.0
    tf = p[P_F_TF] if moving else 0.0
    em_j = p[P_F_K] * i_f * wv * distance
    shaft_j = em_j - tf * wv * distance
    fl[E_NO_LOAD_LOSS] += tf * wv * distance
    fl[E_GEAR_LOSS] += shaft_j - force_f * distance
    copper_f = r_f * i_f * i_f * h
    electrical_j += em_j + copper_f
    tf = p[P_R_TF] if moving else 0.0
    em_j = p[P_R_K] * i_r * wv * distance
    shaft_j = em_j - tf * wv * distance
    fl[E_NO_LOAD_LOSS] += tf * wv * distance
    fl[E_GEAR_LOSS] += shaft_j - force_r * distance
    copper_r = r_r * i_r * i_r * h
    electrical_j += em_j + copper_r
    fl[E_COPPER_FRONT] += copper_f
    fl[E_COPPER_REAR] += copper_r
    recovered = 0.0
    if electrical_j >= 0.0:
        bus_j = electrical_j / p[P_A_EFF]
    elif p[P_A_REGEN] != 0.0:
        bus_j = electrical_j * p[P_A_EFF]
        recovered = -bus_j
    else:
        bus_j = 0.0
    fl[E_AMPLIFIER_LOSS] += bus_j - electrical_j
    x[X_PENDING_J] = -bus_j
    return distance, v1, recovered, abs(i_f), abs(i_r)


def plant_step(p, x, line, nspan, noise, fl, t, h, mode, front_a, duty, vset):
    """SimulatedPlant.step: the state in x after one step, its energy terms in fl (zeroed
    first); (span of the step's mid-point, recovered [J], sensors still fed)."""
    for i in range(E_SIZE):
        fl[i] = 0.0
    v0 = x[X_V]
    y0 = x[X_GEO_ELEV]
    mid = min(x[X_POS] + 0.5 * max(v0, 0.0) * h, p[P_TOTAL_M])
    span_index, _, slope, _ = geometry_kept(x, line, nspan, mid)
    r_f = r_front(p, x[X_TWF])
    r_r = r_rear(p, x[X_TWR])
    x[X_DRIVE_LIMITED] = 0.0
    recovered = 0.0
    i_f = 0.0
    i_r = 0.0
    rms_f = 0.0
    rms_r = 0.0
    if mode == MODE_HOLD and (
        x[X_CLAMPED] != 0.0 or abs(v0) <= p[P_CLAMP_V] or x[X_POS] >= p[P_TOTAL_M]
    ):
        if x[X_CLAMPED] == 0.0:
            fl[E_CLAMP_J] += 0.5 * p[P_M_EFF] * v0 * v0
        x[X_CLAMPED] = 1.0
        distance = 0.0
        v1 = 0.0
    elif mode == MODE_SERVO:
        x[X_CLAMPED] = 0.0
        wheel_f, wheel_r = wheel_slopes(line, nspan, span_index, mid, slope)
        distance, v1, recovered, i_f, i_r = servo(
            p, x, fl, vset, v0, slope, wheel_f, wheel_r, r_f, r_r, h
        )
        rms_f = i_f
        rms_r = i_r
    else:
        x[X_CLAMPED] = 0.0
        distance, v1, recovered, i_f, rms_f, i_r, rms_r = brake(
            p, x, fl, front_a, duty, v0, slope, r_f, r_r, h
        )
    x[X_POS] = min(x[X_POS] + distance, p[P_TOTAL_M])
    x[X_V] = v1
    span_now, y1, slope_now, _ = geometry_kept(x, line, nspan, x[X_POS])
    x[X_GEO_SPAN] = span_now
    x[X_GEO_ELEV] = y1
    x[X_GEO_SLOPE] = slope_now
    wire_j = wire_energy(line, span_now, x[X_POS])
    fl[E_WIRE_STORED] += wire_j - x[X_WIRE_J]
    x[X_WIRE_J] = wire_j
    drop_j = p[P_MASS] * GRAVITY_M_PER_S2 * (y0 - y1)
    if drop_j >= 0.0:
        fl[E_POTENTIAL_RELEASED] += drop_j
    else:
        fl[E_POTENTIAL_GAINED] -= drop_j
    fl[E_KINETIC_RELEASED] += 0.5 * p[P_M_EFF] * (v0 * v0 - v1 * v1)
    battery(p, x, fl, h)
    heat(p, x, fl, h, distance, rms_f, rms_r)
    fed = sensors(p, x, noise, t + h, h)
    x[X_LAST_IF] = i_f
    x[X_LAST_IR] = i_r
    x[X_LAST_RMSF] = rms_f
    x[X_LAST_RMSR] = rms_r
    x[X_LAST_MODE] = mode
    x[X_LAST_SPAN] = span_index
    return span_index, recovered, fed
