"""Tests for linewalk.core.models.thermal, in layers: hand-computed values (runaway current, coupled
time constants, steady rise), physics invariants (exactness of the step, energy balance), and an
independent solver (scipy solve_ivp on the same ODE, scipy.linalg.expm on the 2x2 kernel).

The ODE under test (the paper, eq. 3-4 and Fig. 4; docs/models.md):

    C_w·dT_w/dt = R_ref·(1 + α·(T_w − T_ref))·I² + P_0 − (T_w − T_s)/R_th1
    C_s·dT_s/dt = (T_w − T_s)/R_th1 − (T_s − T_A)/R_th2,mod
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from linewalk.core.drivetrain import motor_unit
from linewalk.core.models.thermal import (
    ThermalNetwork,
    linear2_step,
    steady_state,
    step,
    time_constants_s,
    transition_step,
)
from linewalk.core.params import presets
from linewalk.core.params.records import MotorParams


def network(name: str = "re40-148877") -> ThermalNetwork:
    return motor_unit(presets.load("motor", name)).thermal


def older_sheet_148877() -> MotorParams:
    """RE 40 148877 with the older datasheet's values (parameters.md, 'older sheet' column)."""
    return presets.load("motor", "re40-148877").model_copy(
        update={
            "terminal_resistance_ohm": 1.16,
            "nominal_current_a": 3.12,
            "rotor_inertia_kg_m2": 134e-7,
            "thermal_time_constant_winding_s": 41.6,
            "thermal_time_constant_motor_s": 1120.0,
        }
    )


def reference_rhs(net: ThermalNetwork, current_a: float, ambient_c: float, extra_w: float):
    """Right-hand side written out independently of thermal._system, with two extra states
    integrating the copper loss and the heat to ambient [J]."""

    def rhs(_t: float, y: np.ndarray) -> list[float]:
        tw, ts = y[0], y[1]
        r_w = net.resistance_ref_ohm * (
            1.0 + net.temperature_coefficient_per_k * (tw - net.reference_temperature_c)
        )
        p_cu = r_w * current_a**2
        q_ws = (tw - ts) / net.winding_housing_resistance_k_per_w
        q_sa = (ts - ambient_c) / net.housing_ambient_resistance_k_per_w
        return [
            (p_cu + extra_w - q_ws) / net.winding_capacity_j_per_k,
            (q_ws - q_sa) / net.housing_capacity_j_per_k,
            p_cu,
            q_sa,
        ]

    return rhs


# Piecewise-constant profile: (duration [s], current [A], ambient [°C], extra loss [W]).
# Includes zero current (cooling), currents near the 148877 rated value, a step of the ambient,
# and the no-load loss term.
PROFILE = [
    (300.0, 3.0, 25.0, 0.0),
    (120.0, 5.0, 25.0, 1.0),
    (200.0, 0.0, 25.0, 0.0),
    (250.0, 2.56, 38.0, 0.99),
    (130.0, 4.2, 38.0, 3.0),
    (400.0, 1.0, 10.0, 0.0),
]


def run_profile_with_step(net: ThermalNetwork, tw0: float, ts0: float, dt: float):
    tw, ts = tw0, ts0
    copper = ambient = extra = 0.0
    for duration, current, amb, p0 in PROFILE:
        n = round(duration / dt)
        assert abs(n * dt - duration) < 1e-12
        for _ in range(n):
            out = step(net, tw, ts, current, amb, dt, p0)
            tw, ts = out.winding_temperature_c, out.housing_temperature_c
            copper += out.copper_loss_j
            ambient += out.heat_to_ambient_j
            extra += out.extra_loss_j
    return tw, ts, copper, ambient, extra


def run_profile_with_solve_ivp(net: ThermalNetwork, tw0: float, ts0: float, method: str):
    y = np.array([tw0, ts0, 0.0, 0.0])
    for duration, current, amb, p0 in PROFILE:
        # restart at every breakpoint: the RHS is discontinuous there
        sol = solve_ivp(
            reference_rhs(net, current, amb, p0),
            (0.0, duration),
            y,
            method=method,
            rtol=1e-10,
            atol=1e-9,
        )
        assert sol.success
        y = sol.y[:, -1]
    return y


# --- hand-computed values ------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "expected_a"),
    [
        # 1/sqrt(α·R_ref·(R_th1+R_th2)) = 1/sqrt(0.0039·1.13·6.58) = 1/sqrt(0.0289978) = 5.8724 A
        ("re40-148877", 5.8724),
        # 1/sqrt(0.0039·0.299·6.58) = 1/sqrt(0.00767294) = 11.416 A
        ("re40-148867", 11.416),
    ],
)
def test_runaway_current_hand_value(name: str, expected_a: float) -> None:
    assert network(name).runaway_current_a() == pytest.approx(expected_a, rel=1e-4)


@pytest.mark.parametrize("name", ["re40-148877", "re40-148867"])
def test_steady_state_is_none_at_and_above_runaway_current(name: str) -> None:
    net = network(name)
    i_run = net.runaway_current_a()
    assert steady_state(net, i_run, 25.0) is None
    assert steady_state(net, 1.0001 * i_run, 25.0) is None
    assert steady_state(net, 3.0 * i_run, 25.0, extra_loss_w=3.0) is None
    # just below it a (very hot but finite) steady state exists
    below = steady_state(net, 0.999 * i_run, 25.0)
    assert below is not None
    assert all(math.isfinite(t) for t in below)
    # 1 − ΣR·α·R_ref·(0.999·I_run)² = 1 − 0.998001 = 0.001999: ΔT_w ≈ 500× the open-loop rise
    assert below[0] > 1000.0


def test_steady_state_hand_value_2_56_a() -> None:
    # parameters.md: "≈ 2.56 A per motor, steady winding ≈ 85 °C at 25 °C ambient" (copper only).
    # R(25 °C) = 1.13 Ω, I² = 6.5536 A², R·I² = 7.40557 W,
    # ΣR·α·R_ref·I² = 6.58·0.0039·1.13·6.5536 = 0.190054, P = 7.40557/0.809946 = 9.14328 W,
    # ΔT_w = 6.58·9.14328 = 60.163 K → T_w = 85.163 °C; ΔT_s = 4.65·9.14328 = 42.516 K.
    tw, ts = steady_state(network(), 2.56, 25.0)  # type: ignore[misc]
    assert tw == pytest.approx(85.163, abs=2e-3)
    assert ts == pytest.approx(67.516, abs=2e-3)


@pytest.mark.parametrize(
    ("current_a", "ambient_c", "extra_w"),
    [(2.56, 25.0, 0.0), (3.17, 25.0, 3.03), (4.0, 38.0, 1.0), (5.5, -10.0, 0.5), (0.0, 40.0, 2.0)],
)
def test_steady_rise_equals_sum_rth_times_power_with_resistance_feedback(
    current_a: float, ambient_c: float, extra_w: float
) -> None:
    # Invariant, tolerance 1e-12 relative (pure algebra): ΔT_w = (R_th1+R_th2)·(R(T_w)·I² + P_0)
    # with R evaluated at the *steady winding temperature* (the R(T) feedback), and
    # ΔT_s = R_th2·(same power): all the heat goes through both resistances in series.
    net = network()
    result = steady_state(net, current_a, ambient_c, extra_w)
    assert result is not None
    tw, ts = result
    r_w = net.resistance_ref_ohm * (
        1.0 + net.temperature_coefficient_per_k * (tw - net.reference_temperature_c)
    )
    power = r_w * current_a**2 + extra_w
    total = net.winding_housing_resistance_k_per_w + net.housing_ambient_resistance_k_per_w
    assert tw - ambient_c == pytest.approx(total * power, rel=1e-12, abs=1e-12)
    assert ts - ambient_c == pytest.approx(
        net.housing_ambient_resistance_k_per_w * power, rel=1e-12, abs=1e-12
    )
    # and the feedback matters: copper loss at R(T_A) would give a smaller rise when I > 0
    if current_a > 0.0:
        r_a = net.resistance_ref_ohm * (
            1.0 + net.temperature_coefficient_per_k * (ambient_c - net.reference_temperature_c)
        )
        assert tw - ambient_c > total * (r_a * current_a**2 + extra_w) * 1.01


def test_coupled_time_constants_from_older_sheet_hand_value() -> None:
    # parameters.md: τ_w = 41.6 s, τ_s = 1120 s, R_th1 = 1.93, R_th2 = 4.65 K/W give coupled
    # time constants ≈ 38 s and ≈ 1224 s. By hand (I = 0): C_w = 41.6/1.93 = 21.554 J/K,
    # C_s = 1120/4.65 = 240.86 J/K; a11 = −1/41.6 = −0.024038, a12 = +0.024038,
    # a21 = 1/(1.93·240.86) = 0.0021512, a22 = −(1/1.93 + 1/4.65)/240.86 = −0.0030440 (1/s).
    # s = tr/2 = −0.013541, det = 0.024038·(0.0030440 − 0.0021512) = 2.1462e-5,
    # q = sqrt(s² − det) = 0.012724 → λ = −0.026265, −0.000817 → τ = 38.07 s, 1224 s.
    net = motor_unit(older_sheet_148877()).thermal
    fast, slow = time_constants_s(net)
    assert fast == pytest.approx(38.0, rel=0.02)
    assert slow == pytest.approx(1224.0, rel=0.02)
    # They are not the datasheet's own τ (the C = τ/R_th split is an approximation): the
    # difference is ≈ 8.5 % and ≈ 9.3 %, well outside the 2 % above.
    assert abs(fast / 41.6 - 1.0) > 0.05
    assert abs(slow / 1120.0 - 1.0) > 0.05


def test_time_constants_match_eigenvalues_of_independent_matrix() -> None:
    # Independent: build A by hand from the node equations, numpy eigenvalues; 1e-10 relative.
    net = network()
    for current in (0.0, 2.0, 4.0):
        k = net.temperature_coefficient_per_k * net.resistance_ref_ohm * current**2
        r1, r2 = net.winding_housing_resistance_k_per_w, net.housing_ambient_resistance_k_per_w
        cw, cs = net.winding_capacity_j_per_k, net.housing_capacity_j_per_k
        a = np.array([[(k - 1 / r1) / cw, 1 / (r1 * cw)], [1 / (r1 * cs), -(1 / r1 + 1 / r2) / cs]])
        lam = np.sort(np.linalg.eigvals(a).real)  # most negative first = fast
        fast, slow = time_constants_s(net, current)
        assert fast == pytest.approx(-1.0 / lam[0], rel=1e-10)
        assert slow == pytest.approx(-1.0 / lam[1], rel=1e-10)
    # current makes the slow mode slower (positive feedback), and runaway makes it infinite
    assert time_constants_s(net, 4.0)[1] > time_constants_s(net, 0.0)[1]
    assert time_constants_s(net, 1.2 * net.runaway_current_a())[1] == math.inf


def test_cooling_decay_rate_equals_slow_time_constant() -> None:
    # Physics: at zero current the late-time excess temperature decays as e^{−t/τ_slow}.
    # After 3000 s the fast mode (τ ≈ 37 s) has died out to e^{−80}; ratio of excess over
    # 500 s must be e^{−500/τ_slow} to 1e-9 relative.
    net = network()
    _, slow = time_constants_s(net, 0.0)
    s1 = step(net, 140.0, 90.0, 0.0, 25.0, 3000.0)
    s2 = step(net, s1.winding_temperature_c, s1.housing_temperature_c, 0.0, 25.0, 500.0)
    ratio = (s2.winding_temperature_c - 25.0) / (s1.winding_temperature_c - 25.0)
    assert ratio == pytest.approx(math.exp(-500.0 / slow), rel=1e-9)


# --- invariants ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("current_a", "extra_w"),
    [(0.0, 0.0), (3.0, 0.0), (4.5, 2.0), (8.0, 0.0)],  # 8 A > runaway
)
def test_one_big_step_equals_many_small_steps(current_a: float, extra_w: float) -> None:
    # Exactness: the step solves the linear ODE exactly, so 1 × 1000 s = 1000 × 1 s = 7 × 142.857 s
    # up to rounding. Tolerance 1e-9 K on temperatures, 1e-9 relative on the integrated heats.
    net = network()
    big = step(net, 30.0, 28.0, current_a, 25.0, 1000.0, extra_w)
    for n in (1000, 7):
        tw, ts, cu, amb, ex = 30.0, 28.0, 0.0, 0.0, 0.0
        for _ in range(n):
            s = step(net, tw, ts, current_a, 25.0, 1000.0 / n, extra_w)
            tw, ts = s.winding_temperature_c, s.housing_temperature_c
            cu, amb, ex = cu + s.copper_loss_j, amb + s.heat_to_ambient_j, ex + s.extra_loss_j
        assert tw == pytest.approx(big.winding_temperature_c, abs=1e-9)
        assert ts == pytest.approx(big.housing_temperature_c, abs=1e-9)
        assert cu == pytest.approx(big.copper_loss_j, rel=1e-9, abs=1e-9)
        assert amb == pytest.approx(big.heat_to_ambient_j, rel=1e-9, abs=1e-9)
        assert ex == pytest.approx(big.extra_loss_j, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize(
    ("tw0", "ts0", "current_a", "ambient_c", "extra_w", "dt"),
    [
        (25.0, 25.0, 3.17, 25.0, 3.03, 600.0),
        (120.0, 80.0, 0.0, 25.0, 0.0, 2000.0),  # cooling: copper 0, all stored heat leaves
        (40.0, 45.0, 2.0, 38.0, 0.5, 0.5),  # housing hotter than winding at first
        (25.0, 25.0, 7.0, 25.0, 0.0, 1500.0),  # above runaway (5.87 A)
    ],
)
def test_energy_balance_closes(
    tw0: float, ts0: float, current_a: float, ambient_c: float, extra_w: float, dt: float
) -> None:
    # First law over the step: copper + extra = C_w·ΔT_w + C_s·ΔT_s + heat_to_ambient, rel 1e-9
    # of the largest term.
    net = network()
    s = step(net, tw0, ts0, current_a, ambient_c, dt, extra_w)
    stored = net.winding_capacity_j_per_k * (s.winding_temperature_c - tw0) + (
        net.housing_capacity_j_per_k * (s.housing_temperature_c - ts0)
    )
    scale = max(abs(s.copper_loss_j), abs(stored), abs(s.heat_to_ambient_j), abs(s.extra_loss_j))
    assert s.copper_loss_j + s.extra_loss_j - stored - s.heat_to_ambient_j == pytest.approx(
        0.0, abs=1e-9 * scale
    )
    assert s.extra_loss_j == pytest.approx(extra_w * dt, rel=1e-15)
    if current_a == 0.0:
        assert s.copper_loss_j == 0.0


def test_long_run_converges_to_steady_state() -> None:
    # 20 000 s is ≈ 18 slow time constants (τ_slow ≈ 1100 s at 2.56 A): the residual is
    # ≈ 60 K·e^{−18} ≈ 1e-6 K. Tolerance 1e-5 K, one big step and 40 steps of 500 s.
    net = network()
    target = steady_state(net, 2.56, 25.0, 0.99)
    assert target is not None
    big = step(net, 25.0, 25.0, 2.56, 25.0, 20_000.0, 0.99)
    assert big.winding_temperature_c == pytest.approx(target[0], abs=1e-5)
    assert big.housing_temperature_c == pytest.approx(target[1], abs=1e-5)
    tw, ts = 25.0, 25.0
    for _ in range(40):
        s = step(net, tw, ts, 2.56, 25.0, 500.0, 0.99)
        tw, ts = s.winding_temperature_c, s.housing_temperature_c
    assert (tw, ts) == pytest.approx(target, abs=1e-5)


# --- independent solver: solve_ivp --------------------------------------------------------------


@pytest.mark.parametrize("method", ["LSODA", "Radau"])
def test_profile_of_steps_matches_solve_ivp(method: str) -> None:
    # 1400 s of a piecewise-constant current/ambient/extra-loss profile in 0.5 s steps against
    # solve_ivp (rtol 1e-10) restarted at each breakpoint. Tolerance 1e-6 K on temperatures
    # (≈ 1e-8 relative) and 1e-7 relative on the integrated copper loss and heat to ambient.
    net = network()
    tw, ts, copper, to_amb, _ = run_profile_with_step(net, 25.0, 25.0, 0.5)
    ref = run_profile_with_solve_ivp(net, 25.0, 25.0, method)
    assert tw == pytest.approx(ref[0], abs=1e-6)
    assert ts == pytest.approx(ref[1], abs=1e-6)
    assert copper == pytest.approx(ref[2], rel=1e-7)
    assert to_amb == pytest.approx(ref[3], rel=1e-7)


def test_above_runaway_matches_solve_ivp_over_finite_horizon() -> None:
    # I = 8 A > 5.87 A for 148877: no steady state, temperatures grow without bound. Compare
    # 3000 s (in 1 s steps) with solve_ivp (LSODA, rtol 1e-10); tolerance 1e-7 relative.
    net = network()
    assert net.runaway_current_a() < 8.0
    tw, ts, copper = 25.0, 25.0, 0.0
    history = []
    for k in range(3000):
        s = step(net, tw, ts, 8.0, 25.0, 1.0)
        tw, ts, copper = s.winding_temperature_c, s.housing_temperature_c, copper + s.copper_loss_j
        if (k + 1) % 1000 == 0:
            history.append(tw)
    sol = solve_ivp(
        reference_rhs(net, 8.0, 25.0, 0.0),
        (0.0, 3000.0),
        [25.0, 25.0, 0.0, 0.0],
        method="LSODA",
        rtol=1e-10,
        atol=1e-9,
        t_eval=[1000.0, 2000.0, 3000.0],
    )
    assert sol.success
    assert history == pytest.approx(list(sol.y[0]), rel=1e-7)
    assert ts == pytest.approx(sol.y[1, -1], rel=1e-7)
    assert copper == pytest.approx(sol.y[2, -1], rel=1e-7)
    # growing without bound: accelerating rise, far past any datasheet limit
    assert history[2] - history[1] > history[1] - history[0] > 0.0
    assert tw > 1000.0


# --- independent solver: scipy.linalg.expm on the 2x2 kernel ------------------------------------


def expm_reference(a: np.ndarray, b: np.ndarray, x0: np.ndarray, dt: float):
    """x(dt) and ∫x dt from expm(A·dt) and A⁻¹ (A invertible), not from an augmented matrix:
    x = Φx0 + A⁻¹(Φ − I)b,  ∫x = A⁻¹(Φ − I)x0 + A⁻²(Φ − I − A·dt)b."""
    phi = expm(a * dt)
    eye = np.eye(2)
    inv = np.linalg.inv(a)
    x = phi @ x0 + inv @ (phi - eye) @ b
    integral = inv @ (phi - eye) @ x0 + inv @ inv @ (phi - eye - a * dt) @ b
    return x, integral


def random_real_spectrum_matrix(rng: np.random.Generator, lam1: float, lam2: float) -> np.ndarray:
    while True:
        v = rng.normal(size=(2, 2))
        if np.linalg.cond(v) < 10.0:
            return v @ np.diag([lam1, lam2]) @ np.linalg.inv(v)


def assert_linear2_matches(a: np.ndarray, b: np.ndarray, x0: np.ndarray, dt: float) -> None:
    got = linear2_step(a[0, 0], a[0, 1], a[1, 0], a[1, 1], b[0], b[1], x0[0], x0[1], dt)
    x, integral = expm_reference(a, b, x0, dt)
    scale_x = max(np.max(np.abs(x)), 1.0)
    scale_i = max(np.max(np.abs(integral)), dt)
    np.testing.assert_allclose(got[:2], x, rtol=0, atol=1e-9 * scale_x)
    np.testing.assert_allclose(got[2:], integral, rtol=0, atol=1e-9 * scale_i)


def test_linear2_step_matches_expm_on_random_stable_matrices() -> None:
    # 200 random A = V·diag(λ1, λ2)·V⁻¹ with λ ∈ [−2, −0.01] 1/s and dt ∈ [0.1, 20] s;
    # tolerance 1e-9 of the result's magnitude.
    rng = np.random.default_rng(20240601)
    for _ in range(200):
        lam = -(10.0 ** rng.uniform(-2.0, 0.3, size=2))
        a = random_real_spectrum_matrix(rng, lam[0], lam[1])
        b = rng.normal(size=2) * 10.0
        x0 = rng.normal(size=2) * 50.0
        assert_linear2_matches(a, b, x0, float(rng.uniform(0.1, 20.0)))


@pytest.mark.parametrize(
    "separation",
    [
        0.0,  # exactly repeated (diagonalisable: A = λ·I + 0): q = 0
        1e-9,  # q·dt ≈ 5e-10 → fallback path
        3e-7,  # q·dt ≈ 1.5e-7 → fallback path
        4e-6,  # q·dt ≈ 2e-6 → closed form, just past the switch
        1e-3,  # well separated
    ],
)
def test_linear2_step_nearly_repeated_eigenvalues(separation: float) -> None:
    # Eigenvalues λ and λ·(1 + separation), λ = −0.1 1/s, dt = 10 s; same 1e-9 tolerance.
    rng = np.random.default_rng(7)
    lam = -0.1
    a = random_real_spectrum_matrix(rng, lam, lam * (1.0 + separation))
    assert_linear2_matches(a, np.array([2.0, -1.0]), np.array([60.0, 30.0]), 10.0)


def test_linear2_step_defective_matrix_matches_jordan_closed_form() -> None:
    # A = [[λ, 1], [0, λ]] (one Jordan block, q = 0 → fallback). Closed form by hand with b = 0:
    # x1(t) = e^{λt}(x1 + t·x2), x2(t) = e^{λt}·x2. λ = −0.2, t = 5: e^{−1} = 0.36788.
    lam, t, x1, x2 = -0.2, 5.0, 3.0, 2.0
    got = linear2_step(lam, 1.0, 0.0, lam, 0.0, 0.0, x1, x2, t)
    e = math.exp(lam * t)
    assert got[0] == pytest.approx(e * (x1 + t * x2), rel=1e-12)
    assert got[1] == pytest.approx(e * x2, rel=1e-12)
    # ∫x2 = x2·(e^{λt} − 1)/λ
    assert got[3] == pytest.approx(x2 * (e - 1.0) / lam, rel=1e-12)


def test_linear2_step_with_a_positive_eigenvalue_matches_expm() -> None:
    # Runaway networks have one positive eigenvalue: the closed form must still hold.
    rng = np.random.default_rng(3)
    a = random_real_spectrum_matrix(rng, 0.003, -0.05)
    assert_linear2_matches(a, np.array([1.0, 0.5]), np.array([30.0, 25.0]), 400.0)


@pytest.mark.parametrize(
    "current_a, loss_w, dt_s", [(0.0, 0.0, 0.5), (2.5, 0.3, 0.5), (4.0, 1.0, 60.0)]
)
def test_the_transition_step_is_the_exact_step_and_its_matrix(current_a, loss_w, dt_s):
    """The filters' step (state and transition matrix) agrees with :func:`step` and with the
    matrix exponential of a finite-difference Jacobian."""
    net = network()
    tw, ts = 70.0, 55.0
    got = transition_step(net, tw, ts, current_a * current_a, loss_w, 30.0, dt_s)
    exact = step(net, tw, ts, current_a, 30.0, dt_s, loss_w)
    assert got[0] == pytest.approx(exact.winding_temperature_c, abs=1e-9)
    assert got[1] == pytest.approx(exact.housing_temperature_c, abs=1e-9)
    eps = 1e-4
    cols = []
    for dw, ds in ((eps, 0.0), (0.0, eps)):
        plus = step(net, tw + dw, ts + ds, current_a, 30.0, dt_s, loss_w)
        cols.append(
            [
                (plus.winding_temperature_c - exact.winding_temperature_c) / eps,
                (plus.housing_temperature_c - exact.housing_temperature_c) / eps,
            ]
        )
    assert got[2:] == pytest.approx((cols[0][0], cols[1][0], cols[0][1], cols[1][1]), abs=1e-6)
