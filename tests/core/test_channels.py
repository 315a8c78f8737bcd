"""Tests for linewalk.core.models.channels (the braking channels, eq. 13-14), in layers: hand values,
invariants (energy identity, pulse-train limit, inverse functions), and independent solvers
(scipy solve_ivp on the chopper circuit, an exact series, scipy.optimize.minimize_scalar)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from linewalk.core.models.channels import (
    battery_current_for_power_a,
    chopper_duty_for_mean,
    chopper_waveform,
    front_current_limit_a,
    front_max_power_current_a,
)

# Rear circuit at 1 m/s with the default robot: E = 0.0603·240 = 14.472 V,
# R(60 °C) = 1.13·(1 + 0.0039·35) = 1.284245 Ω, R_Z = 0.5 Ω, L = 0.33 mH.
EMF_V = 14.472
R_W = 1.13 * (1.0 + 0.0039 * 35.0)
R_Z = 0.5
L_H = 0.33e-3
LOOP = R_W + R_Z
TAU = L_H / LOOP  # 1.8496e-4 s
I_PEAK = EMF_V / LOOP


def close(expected: float, rel: float) -> object:
    """pytest.approx with a purely relative tolerance (its default abs=1e-12 would swamp the
    tiny per-unit values of short pulses)."""
    return pytest.approx(expected, rel=rel, abs=0.0)


def simulate_period(duty: float, period_s: float) -> tuple[float, float, float]:
    """Mean, RMS² and turn-off current [A, A², A] of one PWM period from the circuit ODE
    L·di/dt = E − (R + R_Z)·i with the switch closed on [0, u·T] (i(0) = 0) and open after
    (no freewheel path: i = 0). Integrated with solve_ivp (DOP853, rtol 1e-12)."""

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        i = y[0]
        return [(EMF_V - LOOP * i) / L_H, i, i * i]

    sol = solve_ivp(
        rhs, (0.0, duty * period_s), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-12, atol=1e-15
    )
    assert sol.success
    i_off, q, q2 = sol.y[:, -1]
    return q / period_s, q2 / period_s, i_off


# --- independent solver --------------------------------------------------------------------------


@pytest.mark.parametrize("frequency_hz", [100.0, 1000.0, 20_000.0])
@pytest.mark.parametrize("duty", [0.001, 0.05, 0.3, 0.7, 0.98])
def test_chopper_waveform_matches_circuit_ode(duty: float, frequency_hz: float) -> None:
    # rtol 1e-6 against the ODE (its own error ≈ 1e-11). T/τ from 0.27 (20 kHz, current never
    # settles) to 54 (100 Hz, almost a pulse train); duty 0.001 at 1 kHz uses the series branch.
    period = 1.0 / frequency_hz
    mean, rms_sq, i_off = simulate_period(duty, period)
    w = chopper_waveform(duty, TAU, period)
    assert w.mean_per_peak * I_PEAK == close(mean, rel=1e-6)
    assert w.rms_sq_per_peak_sq * I_PEAK**2 == close(rms_sq, rel=1e-6)
    assert w.turn_off_per_peak * I_PEAK == close(i_off, rel=1e-6)


def test_chopper_waveform_hand_value() -> None:
    # τ/T = 0.2, u = 0.4 → a = 2: e1 = 1 − e^{−2} = 0.8646647, e2 = 1 − e^{−4} = 0.9816844.
    # mean = 0.4 − 0.2·0.8646647 = 0.2270671; rms² = 0.4 − 0.4·0.8646647 + 0.1·0.9816844 =
    # 0.1523025; turn-off = 0.8646647.
    w = chopper_waveform(0.4, 0.2e-3, 1e-3)
    assert w.mean_per_peak == close(0.2270671, rel=1e-6)
    assert w.rms_sq_per_peak_sq == close(0.1523025, rel=1e-6)
    assert w.turn_off_per_peak == close(0.8646647, rel=1e-6)


def test_chopper_waveform_limits() -> None:
    assert chopper_waveform(0.0, TAU, 1e-3) == chopper_waveform(-0.1, TAU, 1e-3)
    zero = chopper_waveform(0.0, TAU, 1e-3)
    assert (zero.mean_per_peak, zero.rms_sq_per_peak_sq, zero.turn_off_per_peak) == (0.0, 0.0, 0.0)
    # switch always closed: continuous current I_p, nothing collapses
    full = chopper_waveform(1.0, TAU, 1e-3)
    assert (full.mean_per_peak, full.rms_sq_per_peak_sq, full.turn_off_per_peak) == (1.0, 1.0, 0.0)


# --- invariants ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("duty", "frequency_hz"),
    [
        (0.98, 1000.0),
        (0.5, 1000.0),
        (0.05, 1000.0),
        (0.5, 20_000.0),
        (0.3, 100.0),
        (0.5 * 1e-2 * TAU * 1000.0, 1000.0),  # a = u·T/τ = 5e-3: series branch
        (1e-4 * TAU * 1000.0, 1000.0),  # a = 1e-4: series branch
    ],
    ids=["u0.98", "u0.5", "u0.05", "u0.5-20kHz", "u0.3-100Hz", "series-a5e-3", "series-a1e-4"],
)
def test_chopper_energy_identity(duty: float, frequency_hz: float) -> None:
    # Per period the source's energy E·∫i dt goes into (R + R_Z)·∫i² dt and ½·L·i_off² (dumped
    # at turn-off): E·mean = (R + R_Z)·rms² + ½·L·i_off²·f. Exact for the real waveform, so
    # 1e-12 relative in any branch of the implementation.
    w = chopper_waveform(duty, TAU, 1.0 / frequency_hz)
    source = EMF_V * w.mean_per_peak * I_PEAK
    sinks = LOOP * w.rms_sq_per_peak_sq * I_PEAK**2 + (
        0.5 * L_H * (w.turn_off_per_peak * I_PEAK) ** 2 * frequency_hz
    )
    assert sinks == close(source, rel=1e-12)


def exact_series(a: float) -> tuple[float, float]:
    """(a − (1 − e^{−a})) and (a − 2(1 − e^{−a}) + (1 − e^{−2a})/2) summed to 30 terms:
    Σ_{n≥2} (−1)^n aⁿ/n! and Σ_{n≥3} (−1)^{n+1}(2^{n−1} − 2)·aⁿ/n! (alternating, terms
    decreasing for a < 1, so math.fsum gives them to ≈ 1e-16 relative)."""
    mean = math.fsum((-1) ** n * a**n / math.factorial(n) for n in range(2, 30))
    rms = math.fsum(
        (-1) ** (n + 1) * (2 ** (n - 1) - 2) * a**n / math.factorial(n) for n in range(3, 30)
    )
    return mean, rms


@pytest.mark.parametrize(
    "a",
    [1e-2 * (1.0 - 1e-12), 5e-3, 1e-3, 1e-5, 2e-2, 0.3],
    ids=["a-just-below-1e-2", "a5e-3", "a1e-3", "a1e-5", "a2e-2", "a0.3"],
)
def test_chopper_waveform_small_pulses_against_exact_series(a: float) -> None:
    # Independent reference for short pulses, where the closed forms cancel: rel 1e-12
    # (per unit of τ/T = ratio, mean/ratio and rms²/ratio are the series above).
    ratio = 0.2
    w = chopper_waveform(a * ratio, ratio * 1e-3, 1e-3)
    mean, rms = exact_series(a)
    assert w.mean_per_peak / ratio == close(mean, rel=1e-12)
    assert w.rms_sq_per_peak_sq / ratio == close(rms, rel=1e-12)
    assert w.turn_off_per_peak == close(-math.expm1(-a), rel=1e-14)


def test_chopper_series_branch_continuous_at_switch_point() -> None:
    # The small-duty series (a < 1e-2) and the closed form must agree at a = 1e-2 to 1e-9
    # relative (both approximate the same smooth function; the closed form's cancellation
    # error there is only ≈ 2·eps/a ≈ 4e-14 for the mean and 3·eps/a² ≈ 7e-12 for the RMS).
    ratio, period = 0.2, 1e-3
    u = 1e-2 * ratio
    below = chopper_waveform(u * (1.0 - 1e-12), ratio * period, period)
    above = chopper_waveform(u * (1.0 + 1e-12), ratio * period, period)
    assert below.mean_per_peak == close(above.mean_per_peak, rel=1e-9)
    assert below.rms_sq_per_peak_sq == close(above.rms_sq_per_peak_sq, rel=1e-9)
    assert below.turn_off_per_peak == close(above.turn_off_per_peak, rel=1e-9)


@pytest.mark.parametrize("duty", [0.1, 0.5, 0.9])
def test_pulse_train_limit(duty: float) -> None:
    # τ ≪ T (τ/T = 1e-4, a = u·T/τ ≥ 1000, e^{−a} = 0): mean = u − τ/T, rms² = u − 1.5·τ/T,
    # i.e. rms² → u·I_p² (the pulse train), not the (u·I_p)² the paper's mean current suggests.
    ratio = 1e-4
    w = chopper_waveform(duty, ratio * 1e-3, 1e-3)
    assert w.rms_sq_per_peak_sq == close(duty, rel=2e-3)
    assert (duty - w.rms_sq_per_peak_sq) / ratio == close(1.5, rel=1e-6)
    assert (duty - w.mean_per_peak) / ratio == close(1.0, rel=1e-6)
    assert w.rms_sq_per_peak_sq > 1.05 * w.mean_per_peak**2


# --- inverse: duty for a mean current ------------------------------------------------------------


@pytest.mark.parametrize("frequency_hz", [100.0, 1000.0, 20_000.0])
@pytest.mark.parametrize("target_duty", [0.003, 0.02, 0.2, 0.5, 0.9])
def test_chopper_duty_for_mean_inverts_mean(target_duty: float, frequency_hz: float) -> None:
    # Round trip through the forward function: mean(duty(m)) = m to 1e-10 relative.
    period = 1.0 / frequency_hz
    m = chopper_waveform(target_duty, TAU, period).mean_per_peak
    u = chopper_duty_for_mean(m, TAU, period, 0.98)
    assert chopper_waveform(u, TAU, period).mean_per_peak == close(m, rel=1e-10)
    assert u == close(target_duty, rel=1e-8)


def test_chopper_duty_for_mean_saturates() -> None:
    period = 1e-3
    top = chopper_waveform(0.98, TAU, period).mean_per_peak
    assert chopper_duty_for_mean(top * 1.01, TAU, period, 0.98) == 0.98
    assert chopper_duty_for_mean(5.0, TAU, period, 0.98) == 0.98
    assert chopper_duty_for_mean(top, TAU, period, 0.98) == 0.98
    assert chopper_duty_for_mean(0.0, TAU, period, 0.98) == 0.0
    assert chopper_duty_for_mean(-0.2, TAU, period, 0.98) == 0.0
    # a lower max duty saturates lower
    top_half = chopper_waveform(0.5, TAU, period).mean_per_peak
    assert chopper_duty_for_mean(0.6, TAU, period, 0.5) == 0.5
    assert chopper_duty_for_mean(0.99 * top_half, TAU, period, 0.5) < 0.5


# --- front channel -------------------------------------------------------------------------------


def test_front_current_limit_is_min_of_three() -> None:
    # E = 14.472 V, R = 1.284245 Ω. (a) R_s 0.15, V_d 1, R_c 0.5, rating 5 A:
    # eq. 13: 14.472/1.434245 = 10.0904 A; zero power: 13.472/1.784245 = 7.5506 A; rating 5 A.
    assert front_current_limit_a(EMF_V, R_W, 0.15, 1.0, 0.5, 5.0) == 5.0
    # (b) rating 20 A: the zero-power current binds
    assert front_current_limit_a(EMF_V, R_W, 0.15, 1.0, 0.5, 20.0) == close(
        13.472 / 1.784245, rel=1e-6
    )
    # (c) R_s 0.5, V_d 0, R_c 0.1: eq. 13 = 14.472/1.784245 = 8.1110 A < 14.472/1.384245 = 10.455 A
    assert front_current_limit_a(EMF_V, R_W, 0.5, 0.0, 0.1, 20.0) == close(
        14.472 / 1.784245, rel=1e-6
    )
    # no EMF, or EMF below the forward drop: nothing can be drawn
    assert front_current_limit_a(0.0, R_W, 0.15, 1.0, 0.5, 5.0) == 0.0
    assert front_current_limit_a(-3.0, R_W, 0.15, 1.0, 0.5, 5.0) == 0.0
    assert front_current_limit_a(0.8, R_W, 0.15, 1.0, 0.5, 5.0) == 0.0


@pytest.mark.parametrize(
    ("emf", "v_d", "r_c"), [(EMF_V, 1.0, 0.5), (4.3, 1.0, 0.5), (30.0, 0.3, 0.05)]
)
def test_front_max_power_current_maximises_converter_output(
    emf: float, v_d: float, r_c: float
) -> None:
    # Independent: maximise η·(E − V_d − (R + R_c)·I)·I numerically (η = 0.92 scales, doesn't
    # move the optimum); bounded Brent, xatol 1e-10 → agreement 1e-6 relative. Hand value for
    # row 1: (14.472 − 1)/(2·1.784245) = 3.77530 A.
    def neg_power(i: float) -> float:
        return -0.92 * (emf - v_d - (R_W + r_c) * i) * i

    upper = (emf - v_d) / (R_W + r_c)
    res = minimize_scalar(
        neg_power, bounds=(0.0, upper), method="bounded", options={"xatol": 1e-10}
    )
    got = front_max_power_current_a(emf, R_W, v_d, r_c)
    assert got == close(res.x, rel=1e-6)
    assert neg_power(got) <= res.fun + 1e-12
    if emf == EMF_V:
        assert got == close(3.77530, rel=1e-5)


def test_front_max_power_current_zero_below_forward_drop() -> None:
    assert front_max_power_current_a(0.9, R_W, 1.0, 0.5) == 0.0


@pytest.mark.parametrize("power_w", [250.0, 1.0, 1e-9, -1e-9, -300.0, -4000.0])
def test_battery_current_for_power_solves_quadratic(power_w: float) -> None:
    # V·I + R·I² = P with V = 51.74 V, R = 0.15 Ω, physical (small) root; 1e-12 relative.
    # Hand value for 250 W: 2·250/(51.74 + sqrt(51.74² + 4·0.15·250)) = 500/(51.74 + 53.1698)
    # = 4.76600 A.
    v, r = 51.74, 0.15
    i = battery_current_for_power_a(power_w, v, r)
    assert v * i + r * i * i == close(power_w, rel=1e-12)
    assert math.copysign(1.0, i) == math.copysign(1.0, power_w)
    assert abs(i) < v / (2.0 * r)  # the root continuous with I = 0 at P = 0
    if power_w == 250.0:
        assert i == close(4.76600, rel=1e-5)


def test_battery_current_beyond_maximum_discharge_power() -> None:
    # P < −V²/(4R) = −51.74²/0.6 = −4461.7 W has no solution: the most the pack can deliver is at
    # I = −V/(2R) = −172.467 A (terminal power −V²/(4R)).
    assert battery_current_for_power_a(-5000.0, 51.74, 0.15) == close(-172.4667, rel=1e-6)
    assert battery_current_for_power_a(0.0, 51.74, 0.15) == 0.0
