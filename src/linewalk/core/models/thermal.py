"""Two-node thermal network of a motor: winding and stator/housing/flange (paper eq. 3-4, Fig. 4).

    C_w·dT_w/dt = R(T_w)·I_rms² + P_0 − (T_w − T_s)/R_th1
    C_s·dT_s/dt = (T_w − T_s)/R_th1 − (T_s − T_A)/R_th2,mod

The paper's eq. 3-4 only state Q = C·ΔT; the balance above is what its Fig. 4 circuit means.
With R(T_w) affine in T_w and I_rms, P_0 constant over a step, the network is linear over the
step and :func:`step` solves it exactly (2×2 matrix functions in closed form, no Euler).
P_0 (friction + iron loss) is put into the winding node, which is how the datasheet's nominal
current accounts for it (see docs/parameters.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from linewalk.core.models.motor import winding_resistance_coefficients, winding_resistance_ohm


@dataclass(frozen=True, slots=True)
class ThermalNetwork:
    """Coefficients of one motor's network [SI, °C]. Build it once per motor and mounting."""

    resistance_ref_ohm: float
    reference_temperature_c: float
    temperature_coefficient_per_k: float
    winding_housing_resistance_k_per_w: float  # R_th1
    housing_ambient_resistance_k_per_w: float  # R_th2,mod (mounting included)
    winding_capacity_j_per_k: float  # C_w
    housing_capacity_j_per_k: float  # C_s

    def runaway_current_a(self) -> float:
        """RMS current above which no steady state exists: α·R_ref·(R_th1+R_th2)·I² = 1 [A]."""
        total = self.winding_housing_resistance_k_per_w + self.housing_ambient_resistance_k_per_w
        return 1.0 / math.sqrt(self.temperature_coefficient_per_k * self.resistance_ref_ohm * total)


def system_matrices(
    net: ThermalNetwork, current_rms_sq_a2: float, extra_loss_w: float, ambient_c: float
) -> tuple[float, float, float, float, float, float]:
    """Matrix A and vector b of x' = A·x + b for x = (T_w, T_s), for a constant RMS current²,
    extra loss [W] and ambient [°C]: (a11, a12, a21, a22, b1, b2)."""
    r1 = net.winding_housing_resistance_k_per_w
    r2 = net.housing_ambient_resistance_k_per_w
    cw = net.winding_capacity_j_per_k
    cs = net.housing_capacity_j_per_k
    r_0, r_per_k = winding_resistance_coefficients(
        net.resistance_ref_ohm, net.reference_temperature_c, net.temperature_coefficient_per_k
    )
    slope = r_per_k * current_rms_sq_a2
    offset = r_0 * current_rms_sq_a2
    a11 = (slope - 1.0 / r1) / cw
    a12 = 1.0 / (r1 * cw)
    a21 = 1.0 / (r1 * cs)
    a22 = -(1.0 / r1 + 1.0 / r2) / cs
    b1 = (offset + extra_loss_w) / cw
    b2 = ambient_c / (r2 * cs)
    return a11, a12, a21, a22, b1, b2


def _phi(z: float) -> tuple[float, float, float]:
    """e^z, (e^z − 1)/z and (e^z − 1 − z)/z², accurate near z = 0."""
    if abs(z) < 1e-4:
        return math.exp(z), 1.0 + z / 2.0 + z * z / 6.0, 0.5 + z / 6.0 + z * z / 24.0
    em1 = math.expm1(z)
    return em1 + 1.0, em1 / z, (em1 - z) / (z * z)


def _matrix_functions(
    a11: float, a12: float, a21: float, a22: float, dt: float
) -> tuple[float, float, float, float, float, float, float, float] | None:
    """The 2×2 matrix functions of A·dt in the form f(A) = mean·I + diff·(A − s·I):
    (exp mean, exp diff, g mean, g diff, h mean, h diff, a11 − s, a22 − s), where
    f = exp(A dt), g = ∫0^dt e^{Aτ}dτ, h = ∫0^dt (dt−τ)e^{Aτ}dτ (real eigenvalues s ± q,
    s = tr/2, q = √(s² − det)); None for (nearly) repeated eigenvalues."""
    s = 0.5 * (a11 + a22)
    disc = s * s - (a11 * a22 - a12 * a21)
    q = math.sqrt(disc) if disc > 0.0 else 0.0
    if q * dt < 1e-6:
        return None
    e1, g1, h1 = _phi((s + q) * dt)
    e2, g2, h2 = _phi((s - q) * dt)
    fe_m, fe_d = 0.5 * (e1 + e2), (e1 - e2) / (2.0 * q)
    fg_m, fg_d = 0.5 * (g1 + g2) * dt, (g1 - g2) * dt / (2.0 * q)
    fh_m, fh_d = 0.5 * (h1 + h2) * dt * dt, (h1 - h2) * dt * dt / (2.0 * q)
    return fe_m, fe_d, fg_m, fg_d, fh_m, fh_d, a11 - s, a22 - s


def linear2_step(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    dt: float,
) -> tuple[float, float, float, float]:
    """Exact solution of x' = A·x + b over dt for a 2×2 A with real eigenvalues.

    Returns (x1(dt), x2(dt), ∫x1 dt, ∫x2 dt). Uses f(A) = ½(f1+f2)·I + (f1−f2)/(2q)·(A − s·I)
    with s = tr/2, q = √(s² − det); eigenvalues s ± q.
    """
    fun = _matrix_functions(a11, a12, a21, a22, dt)
    if fun is None:
        return _linear2_step_expm(a11, a12, a21, a22, b1, b2, x1, x2, dt)
    fe_m, fe_d, fg_m, fg_d, fh_m, fh_d, m11, m22 = fun

    def apply(mean: float, diff: float, v1: float, v2: float) -> tuple[float, float]:
        return mean * v1 + diff * (m11 * v1 + a12 * v2), mean * v2 + diff * (a21 * v1 + m22 * v2)

    p1, p2 = apply(fe_m, fe_d, x1, x2)
    q1, q2 = apply(fg_m, fg_d, b1, b2)
    r1, r2 = apply(fg_m, fg_d, x1, x2)
    w1, w2 = apply(fh_m, fh_d, b1, b2)
    return p1 + q1, p2 + q2, r1 + w1, r2 + w2


def _linear2_step_expm(
    a11: float,
    a12: float,
    a21: float,
    a22: float,
    b1: float,
    b2: float,
    x1: float,
    x2: float,
    dt: float,
) -> tuple[float, float, float, float]:
    """Fallback for (nearly) repeated eigenvalues: augmented matrix exponential (scipy)."""
    import numpy as np
    from scipy.linalg import expm

    # state (x1, x2, ∫x1, ∫x2, 1)
    m = np.zeros((5, 5))
    m[0, 0], m[0, 1], m[1, 0], m[1, 1] = a11, a12, a21, a22
    m[0, 4], m[1, 4] = b1, b2
    m[2, 0], m[3, 1] = 1.0, 1.0
    out = expm(m * dt) @ np.array([x1, x2, 0.0, 0.0, 1.0])
    return float(out[0]), float(out[1]), float(out[2]), float(out[3])


def transition(
    a11: float, a12: float, a21: float, a22: float, b1: float, b2: float, dt_s: float
) -> tuple[float, float, float, float, float, float]:
    """e^{A·dt} (f11, f12, f21, f22) and the forced response ∫e^{Aτ}dτ·b (g1, g2) of x' = A·x + b.

    The closed form of :func:`linear2_step` (real eigenvalues s ± q) as a transition matrix,
    for the observer's covariance and the planners' held-loss steps; for (nearly) repeated
    eigenvalues it falls back to that function on the unit vectors.
    """
    fun = _matrix_functions(a11, a12, a21, a22, dt_s)
    if fun is None:
        c1, c2, _, _ = linear2_step(a11, a12, a21, a22, b1, b2, 0.0, 0.0, dt_s)
        u1, u2, _, _ = linear2_step(a11, a12, a21, a22, 0.0, 0.0, 1.0, 0.0, dt_s)
        v1, v2, _, _ = linear2_step(a11, a12, a21, a22, 0.0, 0.0, 0.0, 1.0, dt_s)
        return u1, v1, u2, v2, c1, c2
    fe_m, fe_d, fg_m, fg_d, _, _, m11, m22 = fun
    f11, f12 = fe_m + fe_d * m11, fe_d * a12
    f21, f22 = fe_d * a21, fe_m + fe_d * m22
    c1 = fg_m * b1 + fg_d * (m11 * b1 + a12 * b2)
    c2 = fg_m * b2 + fg_d * (a21 * b1 + m22 * b2)
    return f11, f12, f21, f22, c1, c2


def transition_step(
    net: ThermalNetwork,
    winding_temperature_c: float,
    housing_temperature_c: float,
    current_rms_sq_a2: float,
    extra_loss_w: float,
    ambient_c: float,
    dt_s: float,
) -> tuple[float, float, float, float, float, float]:
    """(T_w⁺, T_s⁺, f11, f12, f21, f22): the exact held step by :func:`transition` with its
    transition matrix, for the filters that also propagate a covariance through it."""
    f11, f12, f21, f22, g1, g2 = transition(
        *system_matrices(net, current_rms_sq_a2, extra_loss_w, ambient_c), dt_s
    )
    tw, ts = winding_temperature_c, housing_temperature_c
    return f11 * tw + f12 * ts + g1, f21 * tw + f22 * ts + g2, f11, f12, f21, f22


def held_loss_coefficients(
    net: ThermalNetwork, dt_s: float
) -> tuple[float, float, float, float, float, float]:
    """(Φ11, Φ12, Φ21, Φ22, Γ1, Γ2) of the step with the winding's heat input P held over dt_s
    (R(T_w) evaluated once, at the step's start): x⁺ = T_A + Φ·(x − T_A) + Γ·P.

    The planners' propagator (the allocator's predictor and the offline NLP): the network of
    :func:`system_matrices` at zero current with a 1 W input, through :func:`transition`."""
    return transition(*system_matrices(net, 0.0, 1.0, 0.0), dt_s)


def held_loss_step(
    coefficients: tuple[float, float, float, float, float, float],
    winding_temperature_c: Any,
    housing_temperature_c: Any,
    heat_input_w: Any,
    ambient_c: float,
) -> tuple[Any, Any]:
    """(T_w, T_s) [°C] after a step of :func:`held_loss_coefficients` with winding heat input
    ``heat_input_w`` [W] (plain arithmetic: floats, arrays or CasADi symbols)."""
    a11, a12, a21, a22, g1, g2 = coefficients
    x1, x2 = winding_temperature_c - ambient_c, housing_temperature_c - ambient_c
    return (
        ambient_c + a11 * x1 + a12 * x2 + g1 * heat_input_w,
        ambient_c + a21 * x1 + a22 * x2 + g2 * heat_input_w,
    )


def heat_input_w(winding_resistance_ohm: Any, current_rms_sq_a2: Any, extra_loss_w: Any) -> Any:
    """The winding node's heat input R(T_w)·I_rms² + P_0 [W] (copper plus no-load loss)."""
    return winding_resistance_ohm * current_rms_sq_a2 + extra_loss_w


def adiabatic_rise_k(
    heat_input_w: float, duration_s: float, winding_capacity_j_per_k: float
) -> float:
    """The most a winding can heat in ``duration_s`` [K]: all of ``heat_input_w`` into its own
    capacity, none passed to the housing (an upper bound of the network's step)."""
    return heat_input_w * duration_s / winding_capacity_j_per_k


@dataclass(frozen=True, slots=True)
class ThermalStep:
    """Result of one exact step: new temperatures and the heat flows integrated over the step."""

    winding_temperature_c: float
    housing_temperature_c: float
    copper_loss_j: float
    extra_loss_j: float
    heat_to_ambient_j: float


def step(
    net: ThermalNetwork,
    winding_temperature_c: float,
    housing_temperature_c: float,
    current_rms_a: float,
    ambient_c: float,
    dt_s: float,
    extra_loss_w: float = 0.0,
) -> ThermalStep:
    """Advance the network by dt_s with constant RMS current, loss P_0 and ambient (exact)."""
    i2 = current_rms_a * current_rms_a
    a11, a12, a21, a22, b1, b2 = system_matrices(net, i2, extra_loss_w, ambient_c)
    tw, ts, int_tw, int_ts = linear2_step(
        a11, a12, a21, a22, b1, b2, winding_temperature_c, housing_temperature_c, dt_s
    )
    alpha = net.temperature_coefficient_per_k
    copper = (
        net.resistance_ref_ohm * i2 * (dt_s + alpha * (int_tw - net.reference_temperature_c * dt_s))
    )
    to_ambient = (int_ts - ambient_c * dt_s) / net.housing_ambient_resistance_k_per_w
    return ThermalStep(tw, ts, copper, extra_loss_w * dt_s, to_ambient)


def steady_state(
    net: ThermalNetwork, current_rms_a: float, ambient_c: float, extra_loss_w: float = 0.0
) -> tuple[float, float] | None:
    """Steady (T_w, T_s) [°C] for a constant current, or None if none exists (thermal runaway).

    ΔT_w = ΣR_th·(R(T_A)·I² + P_0) / (1 − ΣR_th·α·R_ref·I²), exact for the affine R(T).
    """
    r1 = net.winding_housing_resistance_k_per_w
    r2 = net.housing_ambient_resistance_k_per_w
    i2 = current_rms_a * current_rms_a
    slope = (
        winding_resistance_coefficients(
            net.resistance_ref_ohm, net.reference_temperature_c, net.temperature_coefficient_per_k
        )[1]
        * i2
    )
    denominator = 1.0 - (r1 + r2) * slope
    if denominator <= 0.0:
        return None
    r_ambient = winding_resistance_ohm(
        ambient_c,
        net.resistance_ref_ohm,
        net.reference_temperature_c,
        net.temperature_coefficient_per_k,
    )
    power = (r_ambient * i2 + extra_loss_w) / denominator
    return ambient_c + (r1 + r2) * power, ambient_c + r2 * power


def time_constants_s(net: ThermalNetwork, current_rms_a: float = 0.0) -> tuple[float, float]:
    """The coupled network's own time constants −1/λ (fast, slow) [s] at a given current.

    Not the datasheet's τ_w, τ_s: splitting C = τ/R_th per node is an approximation.
    A non-positive slow value means runaway (an eigenvalue ≥ 0): returned as math.inf.
    """
    a11, a12, a21, a22, _, _ = system_matrices(net, current_rms_a**2, 0.0, 0.0)
    s = 0.5 * (a11 + a22)
    q = math.sqrt(max(s * s - (a11 * a22 - a12 * a21), 0.0))
    fast, slow = s - q, s + q
    return -1.0 / fast, (-1.0 / slow if slow < 0.0 else math.inf)
