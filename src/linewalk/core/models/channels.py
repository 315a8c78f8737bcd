"""The two braking channels (paper eq. 13-14) and the servo amplifier, as pure functions.

Front, regenerative: a DC-DC converter draws a controlled current I_1 from the braking motor
and charges the battery. The most current the circuit can drive is E/(R(T_w1) + R_s) (eq. 13);
the converter also cannot draw more than its rating, nor so much that its own input voltage
(after its forward drop V_d and conduction resistance R_c) falls to zero.
Power chain: E·I_1 = R(T_w1)·I_1² + (V_d + R_c·I_1)·I_1 + P_conv,in
             P_conv,in·η_c = P_battery,terminal.

Rear, dynamic: R_Z switched in series with the motor by a plain switch with no freewheel path,
duty u at f_PWM. In each period the current rises from 0 as I_p·(1 − e^{−t/τ}), τ = L/(R+R_Z),
I_p = E/(R+R_Z), and collapses into the switch's snubber when it opens (½·L·i² per period).
The winding heats with this waveform's RMS current; for f_PWM ≫ 1/τ it tends to I_rms² = u·I_p²
(pulse train), not the (u·I_p)² that the paper's mean-current eq. 14 would suggest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from linewalk.core.models.ops import FLOAT, namespace


@dataclass(frozen=True, slots=True)
class ChopperWaveform:
    """Mean, RMS and turn-off current of the rear channel [A] per unit of peak current I_p."""

    mean_per_peak: float
    rms_sq_per_peak_sq: float
    turn_off_per_peak: float


def _short_pulse(a: Any, ratio: Any) -> tuple[Any, Any]:
    """(mean, rms²) per peak as series for a = u/ratio < 1e-2, where the closed forms cancel
    badly: mean/ratio = Σ(−1)ⁿ aⁿ/n! (n ≥ 2); rms²/ratio = Σ(−1)ⁿ⁺¹ (2ⁿ⁻¹ − 2) aⁿ/n! (n ≥ 3)."""
    mean = (
        ratio
        * a
        * a
        * (0.5 - a * (1 / 6 - a * (1 / 24 - a * (1 / 120 - a * (1 / 720 - a / 5040)))))
    )
    rms_sq = (
        ratio
        * a**3
        * (
            1 / 3
            - a
            * (
                1 / 4
                - a * (7 / 60 - a * (1 / 24 - a * (31 / 2520 - a * (1 / 320 - a * 127 / 181440))))
            )
        )
    )
    return mean, rms_sq


def _closed_form(duty: Any, ratio: Any, e1: Any, e2: Any) -> tuple[Any, Any]:
    """(mean, rms²) per peak: u − ratio·(1 − e^{−a}), u − 2·ratio·(1 − e^{−a}) + ratio·(1 − e^{−2a})/2."""
    return duty - ratio * e1, duty - 2.0 * ratio * e1 + 0.5 * ratio * e2


def _shape_float(duty: float, ratio: float) -> tuple[float, float, float]:
    """:func:`chopper_shape` for floats: only the branch taken is evaluated (the hot path)."""
    if duty <= 0.0:
        return 0.0, 0.0, 0.0
    if duty >= 1.0:  # switch permanently closed: continuous current I_p
        return 1.0, 1.0, 0.0
    a = duty / ratio
    e1 = -math.expm1(-a)  # 1 − e^{−a}
    if a < 1e-2:
        return (*_short_pulse(a, ratio), e1)
    return (*_closed_form(duty, ratio, e1, -math.expm1(-2.0 * a)), e1)


def chopper_shape(duty: Any, ratio: Any) -> tuple[Any, Any, Any]:
    """(mean/peak, rms²/peak², turn-off/peak) of the series-switch current for duty u and
    ratio = τ/T_PWM, over :func:`~linewalk.core.models.ops.namespace` (floats, arrays, CasADi).

    Per period the current is I_p·(1 − e^{−t/τ}) for t < u·T, a = u/ratio.
    """
    ops = namespace(duty, ratio)
    if ops is FLOAT:
        return _shape_float(duty, ratio)
    a = duty / ratio
    e1 = -ops.expm1(-a)
    s_mean, s_rms = _short_pulse(a, ratio)
    c_mean, c_rms = _closed_form(duty, ratio, e1, -ops.expm1(-2.0 * a))
    short = a < 1e-2
    off = duty <= 0.0
    on = duty >= 1.0
    return (
        ops.where(off, 0.0, ops.where(on, 1.0, ops.where(short, s_mean, c_mean))),
        ops.where(off, 0.0, ops.where(on, 1.0, ops.where(short, s_rms, c_rms))),
        ops.where(off, 0.0, ops.where(on, 0.0, e1)),
    )


def chopper_waveform(duty: float, time_constant_s: float, period_s: float) -> ChopperWaveform:
    """Closed-form shape of the series-switch current for duty u (0 ≤ u ≤ 1) (floats)."""
    if duty <= 0.0:  # no pulse (also where τ = 0 would divide by zero)
        return ChopperWaveform(0.0, 0.0, 0.0)
    return ChopperWaveform(*_shape_float(duty, time_constant_s / period_s))


def rear_rms_from_mean_a(mean_a: float, wave: ChopperWaveform) -> float:
    """RMS current of the rear channel [A] from its mean current and the waveform's shape.

    Where the shape has no mean (no pulse) the mean itself is returned: a current that flows
    has an RMS value of at least its mean."""
    if wave.mean_per_peak <= 0.0:
        return mean_a
    return mean_a * math.sqrt(wave.rms_sq_per_peak_sq) / wave.mean_per_peak


def chopper_duty_for_mean(
    mean_per_peak: float, time_constant_s: float, period_s: float, max_duty: float
) -> float:
    """Duty u giving a mean current of ``mean_per_peak``·I_p (Newton on a monotone function).

    Returns max_duty when the request exceeds what max_duty gives, 0 for requests ≤ 0."""
    if mean_per_peak <= 0.0:
        return 0.0
    ratio = time_constant_s / period_s
    top = chopper_waveform(max_duty, time_constant_s, period_s).mean_per_peak
    if mean_per_peak >= top:
        return max_duty
    # mean/ratio = a − 1 + e^{−a} (a = u/ratio) is a²/2 for small a and a − 1 for large a;
    # a = √(q·(q + 2)), q = mean/ratio, meets both, so Newton needs a few steps from there.
    # Its derivative in u is 1 − e^{−a}; the mean itself is the shape's (its series where
    # the closed form cancels), so a request of rounding size converges too.
    q = mean_per_peak / ratio
    u = min(max_duty, ratio * math.sqrt(q * (q + 2.0)))
    for _ in range(30):
        a = u / ratio
        dg = -math.expm1(-a)
        if dg <= 1e-300:
            break
        mean = _short_pulse(a, ratio)[0] if a < 1e-2 else _closed_form(u, ratio, dg, 0.0)[0]
        step = (mean - mean_per_peak) / dg
        u -= step
        if abs(step) < 1e-13:
            break
    return min(max(u, 0.0), max_duty)


def chopper_duty_for_rms_a(
    rms_a: float, peak_a: float, time_constant_s: float, period_s: float, max_duty: float
) -> float:
    """Largest duty whose RMS current I_p·√(rms²/peak²) stays at or below ``rms_a`` [A]
    (bisection: RMS grows monotonically with duty); max_duty if even that stays below."""
    wave = chopper_waveform(max_duty, time_constant_s, period_s)
    if peak_a * math.sqrt(wave.rms_sq_per_peak_sq) <= rms_a:
        return max_duty
    lo, hi = 0.0, max_duty
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        w = chopper_waveform(mid, time_constant_s, period_s)
        if peak_a * math.sqrt(w.rms_sq_per_peak_sq) > rms_a:
            hi = mid
        else:
            lo = mid
    return lo


def regen_circuit_current_a(
    back_emf: Any, winding_resistance: Any, battery_internal_resistance_ohm: float
) -> Any:
    """Most current the front circuit can drive, E/(R(T_w1) + R_s) [A] (eq. 13)."""
    return back_emf / (winding_resistance + battery_internal_resistance_ohm)


def converter_zero_power_current_a(
    back_emf: Any,
    winding_resistance: Any,
    forward_voltage_v: float,
    conduction_resistance_ohm: float,
) -> Any:
    """Current at which the converter's input voltage falls to zero, (E − V_d)⁺/(R + R_c) [A]."""
    ops = namespace(back_emf, winding_resistance)
    return ops.fmax(back_emf - forward_voltage_v, 0.0) / (
        winding_resistance + conduction_resistance_ohm
    )


def front_current_limit_a(
    back_emf: float,
    winding_resistance: float,
    battery_internal_resistance_ohm: float,
    forward_voltage_v: float,
    conduction_resistance_ohm: float,
    max_input_current_a: float,
) -> float:
    """Largest regenerative current the front circuit can draw [A] (eq. 13, converter limits)."""
    if back_emf <= 0.0:
        return 0.0
    eq13 = regen_circuit_current_a(back_emf, winding_resistance, battery_internal_resistance_ohm)
    zero_power = converter_zero_power_current_a(
        back_emf, winding_resistance, forward_voltage_v, conduction_resistance_ohm
    )
    return min(eq13, zero_power, max_input_current_a)


def front_max_power_current_a(
    back_emf: Any,
    winding_resistance: Any,
    forward_voltage_v: float,
    conduction_resistance_ohm: float,
) -> Any:
    """Current that maximises the converter's output power, (E − V_d)/(2·(R + R_c)) [A]."""
    ops = namespace(back_emf, winding_resistance)
    return ops.fmax(back_emf - forward_voltage_v, 0.0) / (
        2.0 * (winding_resistance + conduction_resistance_ohm)
    )


def converter_output_power_w(
    back_emf: Any,
    current_a: Any,
    winding_resistance: Any,
    forward_voltage_v: float,
    conduction_resistance_ohm: float,
    efficiency: float,
) -> Any:
    """Converter output power η·((E − V_d)⁺·I_1 − (R(T_w1) + R_c)·I_1²) [W] at a constant
    front current (the power chain above)."""
    ops = namespace(back_emf, current_a, winding_resistance)
    head = ops.fmax(back_emf - forward_voltage_v, 0.0)
    return efficiency * (
        head * current_a - (winding_resistance + conduction_resistance_ohm) * current_a * current_a
    )


def charge_limited_current_a(
    back_emf: float,
    winding_resistance: float,
    forward_voltage_v: float,
    conduction_resistance_ohm: float,
    efficiency: float,
    max_output_power_w: float,
) -> float:
    """Front current at which the converter's output reaches ``max_output_power_w`` [A] (the
    smaller root of :func:`converter_output_power_w` = P); inf if it never does."""
    rc = winding_resistance + conduction_resistance_ohm
    head = back_emf - forward_voltage_v
    disc = head * head - 4.0 * rc * max_output_power_w / efficiency
    if disc <= 0.0:
        return math.inf
    return (head - math.sqrt(disc)) / (2.0 * rc)


#: share of the supply voltage a servo amplifier can put across the motor (its output stage's drop)
SERVO_VOLTAGE_SHARE = 0.95


def servo_drive_current_limit_a(
    bus_voltage_v: float, back_emf: float, winding_resistance: float, max_current_a: float
) -> float:
    """Most driving current a servo amplifier pushes [A]: its rating, or what the supply voltage
    less the back-EMF drives through the winding."""
    return min(
        max_current_a,
        max((SERVO_VOLTAGE_SHARE * bus_voltage_v - back_emf) / winding_resistance, 0.0),
    )


def battery_current_for_power_a(
    power_w: float, open_circuit_v: float, internal_resistance_ohm: float
) -> float:
    """Battery current (> 0 charging) for a terminal power P = V_oc·I + R_s·I² [A]."""
    disc = open_circuit_v * open_circuit_v + 4.0 * internal_resistance_ohm * power_w
    if disc < 0.0:
        return -open_circuit_v / (2.0 * internal_resistance_ohm)  # most the pack can deliver
    return 2.0 * power_w / (open_circuit_v + math.sqrt(disc))
