"""The elastic catenary of one span carrying vertical point loads, as pure functions.

The wire is described by its material coordinate p [m], the unstretched arc length from tower A
(0 ≤ p ≤ L0). It has weight W0 [N/m] per unstretched metre and axial stiffness EA [N]; it is
perfectly flexible and linearly elastic (strain T/EA). Point loads P_k [N] hang at material
points p_k. With H the horizontal tension (the same everywhere: every load is vertical) and V(p)
the vertical component of the tension, positive where the wire rises toward tower B,

    V(p) = V_A + W0·p + Σ_{p_k < p} P_k,      T(p) = √(H² + V(p)²),

and between loads each piece of wire is an elastic catenary (H. M. Irvine, *Cable Structures*,
MIT Press 1981, ch. 1, the elastic catenary in Lagrangian coordinates; here summed over the
pieces between loads):

    x(p) = H·p/EA + (H/W0)·Σ_pieces [asinh(V/H)]_start^end,
    y(p) = (V_A·p + W0·p²/2 + Σ_{p_k<p} P_k·(p − p_k))/EA + (1/W0)·Σ_pieces [T]_start^end,

with (x, y) measured from tower A. The two unknowns H and V_A follow from reaching tower B:
x(L0) = L, y(L0) = h_B − h_A (`solve_span`, scipy.optimize.root with the analytic Jacobian).
The slope of the wire is dy/dx = V/H: at a load it kinks from atan(V_before/H) to
atan((V_before + P)/H).

Model limits: the wire's bending stiffness, wind, ice, temperature and the swing of the tower
clamps are ignored; a load is applied at a point (a wheel's contact arc, ≈ 5 cm, is not
resolved). Loads at p = 0 or p = L0 go straight into the tower.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from scipy.optimize import root

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(24)


class ElasticSpan(NamedTuple):
    """One span's wire as the elastic model sees it (SI)."""

    horizontal_length_m: float
    """L: horizontal distance from tower A to tower B [m]."""
    height_difference_m: float
    """h_B − h_A [m]."""
    unstretched_length_m: float
    """L0: length of the wire between the towers without tension [m]."""
    weight_n_per_m: float
    """W0: weight per unstretched metre [N/m]."""
    axial_stiffness_n: float
    """EA [N]; math.inf for an inextensible wire."""


class PointLoad(NamedTuple):
    """A vertical load on the wire."""

    material_position_m: float
    """p_k: unstretched arc length from tower A [m], in [0, L0]."""
    load_n: float
    """P_k: weight it carries, > 0 pulling down [N]."""


class SpanSolution(NamedTuple):
    """The two unknowns of a loaded span."""

    horizontal_tension_n: float
    """H [N]."""
    start_vertical_tension_n: float
    """V_A: vertical component of the tension at tower A [N], > 0 where the wire rises from A."""


class MaterialPoint(NamedTuple):
    """Where a material point of the wire is, and the tension's vertical component there."""

    x_m: float
    """Horizontal distance from tower A [m]."""
    y_m: float
    """Elevation above tower A's attachment [m]."""
    vertical_tension_before_n: float
    """V just before the point (toward A) [N]; the slope there is atan(V/H)."""
    vertical_tension_after_n: float
    """V just after the point (toward B) [N]: larger by the loads hung exactly there."""


def _walk(
    span: ElasticSpan, loads: Sequence[PointLoad], h: float, v_a: float, p_end: float
) -> tuple[float, float, float, float, float, float, float, float]:
    """Sums over the pieces of wire from p = 0 to p_end.

    Returns (Σ[asinh(V/H)], Σ[T], Σ[g(V)], Σ[1/T], Σ[V/T], V before p_end, Σ P_k·(p_end − p_k)
    over loads before p_end, Σ P_k at p_end) where [f] is f(V_end) − f(V_start) of a piece and
    g(V) = asinh(V/H) − V/T (for ∂x/∂H).
    """
    w0 = span.weight_n_per_m
    asinh_sum = t_sum = g_sum = inv_t_sum = sin_sum = moment = 0.0
    v = v_a
    q = 0.0
    at_end = 0.0
    segment_starts: list[tuple[float, float]] = []
    for p_k, load in loads:
        if p_k < p_end:
            segment_starts.append((p_k, load))
        elif p_k == p_end:
            at_end += load
    for p_k, load in [*segment_starts, (p_end, 0.0)]:
        v_end = v + w0 * (p_k - q)
        t0 = math.hypot(h, v)
        t1 = math.hypot(h, v_end)
        a0 = math.asinh(v / h)
        a1 = math.asinh(v_end / h)
        asinh_sum += a1 - a0
        t_sum += (v_end - v) * (v_end + v) / (t1 + t0)
        g_sum += (a1 - v_end / t1) - (a0 - v / t0)
        inv_t_sum += 1.0 / t1 - 1.0 / t0
        sin_sum += v_end / t1 - v / t0
        moment += load * (p_end - p_k)
        v = v_end + load
        q = p_k
    v_before = v  # the final piece adds no load
    return asinh_sum, t_sum, g_sum, inv_t_sum, sin_sum, v_before, moment, at_end


def _end_residual(
    z: np.ndarray, span: ElasticSpan, loads: Sequence[PointLoad]
) -> tuple[np.ndarray, np.ndarray]:
    """Miss at tower B [m] and its Jacobian for unknowns z = (ln H, V_A): H stays positive."""
    h, v_a = math.exp(min(max(float(z[0]), -100.0), 100.0)), float(z[1])  # finite for any step
    w0, ea, l0 = span.weight_n_per_m, span.axial_stiffness_n, span.unstretched_length_m
    asinh_sum, t_sum, g_sum, inv_t_sum, sin_sum, _, moment, _ = _walk(span, loads, h, v_a, l0)
    x_end = h * l0 / ea + h / w0 * asinh_sum
    y_end = (v_a * l0 + 0.5 * w0 * l0 * l0 + moment) / ea + t_sum / w0
    residual = np.array([x_end - span.horizontal_length_m, y_end - span.height_difference_m])
    # ∂/∂H, ∂/∂V_A; the first column times H for ∂/∂ln H
    jacobian = np.array(
        [
            [h * (l0 / ea + g_sum / w0), h * inv_t_sum / w0],
            [h * h * inv_t_sum / w0, l0 / ea + sin_sum / w0],
        ]
    )
    return residual, jacobian


def solve_span(
    span: ElasticSpan, loads: Sequence[PointLoad] = (), guess: SpanSolution | None = None
) -> SpanSolution:
    """H and V_A [N] with which the loaded wire reaches tower B.

    `loads` must be sorted by material position, each within [0, L0]. `guess` (a nearby
    solution) speeds up a sequence of solves; if the solver fails from it, or without one, it
    starts from a taut-string estimate. Raises ValueError if scipy's solver does not reach
    tower B within 1e-9 m (per km of span) from either.
    """
    _check_loads(span, loads)
    starts = [guess] if guess is not None else []
    starts.append(_taut_guess(span, loads))
    tolerance = 1e-9 * max(1.0, span.horizontal_length_m / 1000.0)
    for start in starts:
        result = root(
            _end_residual,
            np.array([math.log(start.horizontal_tension_n), start.start_vertical_tension_n]),
            args=(span, tuple(loads)),
            jac=True,
            method="hybr",
            options={"xtol": 1e-14},
        )
        miss = float(np.max(np.abs(result.fun)))
        if miss <= tolerance:
            return SpanSolution(math.exp(float(result.x[0])), float(result.x[1]))
    raise ValueError(
        f"elastic span solve did not converge: miss at tower B {miss!r} m "
        f"(span L = {span.horizontal_length_m} m, L0 = {span.unstretched_length_m} m, "
        f"loads {list(loads)!r}); scipy says {result.message!r}"
    )


def lever_guess(
    span: ElasticSpan, loads: Sequence[PointLoad], unloaded: SpanSolution
) -> SpanSolution:
    """A start for a loaded solve from the unloaded solution: the same H, and tower A carrying
    each load's lever share P·(1 − p/L0)."""
    v_a = unloaded.start_vertical_tension_n
    for p_k, load in loads:
        v_a -= load * (1.0 - p_k / span.unstretched_length_m)
    return SpanSolution(unloaded.horizontal_tension_n, v_a)


def _check_loads(span: ElasticSpan, loads: Sequence[PointLoad]) -> None:
    last = 0.0
    for p_k, load in loads:
        if not (last <= p_k <= span.unstretched_length_m and load >= 0.0):
            raise ValueError(
                f"loads must be sorted, within [0, {span.unstretched_length_m!r}] m and "
                f"non-negative [N]; got {list(loads)!r}"
            )
        last = p_k


def _taut_guess(span: ElasticSpan, loads: Sequence[PointLoad]) -> SpanSolution:
    """A start for Newton: the inextensible parabola with the same slack, loads by the lever."""
    length, rise, l0 = span.horizontal_length_m, span.height_difference_m, span.unstretched_length_m
    chord = math.hypot(length, rise)
    slack = max(l0 - chord, 1e-6 * chord)
    total = span.weight_n_per_m * l0
    # parabola: slack ≈ 8·sag²/(3·chord), sag = W·L/(8H)
    sag = math.sqrt(3.0 * chord * slack / 8.0)
    h = (total + sum(p for _, p in loads)) * length / (8.0 * sag)
    v_a = h * rise / length - 0.5 * total
    for p_k, load in loads:
        v_a -= load * (1.0 - p_k / l0)
    return SpanSolution(h, v_a)


def point_at(
    span: ElasticSpan, loads: Sequence[PointLoad], solution: SpanSolution, p_m: float
) -> MaterialPoint:
    """Position of material point p [m] of the solved span, and V just before and after it."""
    h, v_a = solution
    w0, ea = span.weight_n_per_m, span.axial_stiffness_n
    asinh_sum, t_sum, _, _, _, v_before, moment, at_point = _walk(span, loads, h, v_a, p_m)
    x = h * p_m / ea + h / w0 * asinh_sum
    y = (v_a * p_m + 0.5 * w0 * p_m * p_m + moment) / ea + t_sum / w0
    return MaterialPoint(x, y, v_before, v_before + at_point)


def wire_energy_j(
    span: ElasticSpan, loads: Sequence[PointLoad], solution: SpanSolution
) -> tuple[float, float]:
    """(gravitational, strain) energy of the span's wire [J], gravity from tower A's elevation.

    Gravity: W0·∫ y dp; strain: ∫ T²/(2·EA) dp (0 for an inextensible wire). Closed forms per
    piece: ∫ T dp = [V·T + H²·asinh(V/H)]/(2·W0), ∫ T² dp = H²·Δp + [V³]/(3·W0).
    """
    h, v_a = solution
    w0, ea, l0 = span.weight_n_per_m, span.axial_stiffness_n, span.unstretched_length_m
    pieces = [(p, load) for p, load in loads if p < l0]
    gravity = strain = 0.0
    y = 0.0
    v = v_a
    q = 0.0
    for p_k, load in [*pieces, (l0, 0.0)]:
        dp = p_k - q
        v_end = v + w0 * dp
        t0, t1 = math.hypot(h, v), math.hypot(h, v_end)
        integral_t = (v_end * t1 - v * t0 + h * h * (math.asinh(v_end / h) - math.asinh(v / h))) / (
            2.0 * w0
        )
        # ∫ y dp over the piece with y = y_start + (V0·u + W0·u²/2)/EA + (T(u) − T0)/W0
        gravity += w0 * (
            y * dp + (v * dp * dp / 2.0 + w0 * dp**3 / 6.0) / ea + (integral_t - t0 * dp) / w0
        )
        strain += (h * h * dp + (v_end**3 - v**3) / (3.0 * w0)) / (2.0 * ea)
        y += (v * dp + 0.5 * w0 * dp * dp) / ea + (v_end - v) * (v_end + v) / (t1 + t0) / w0
        v = v_end + load
        q = p_k
    return gravity, strain


def stretched_arc_m(
    span: ElasticSpan, loads: Sequence[PointLoad], solution: SpanSolution, p_m: float
) -> float:
    """Length [m] of the stretched wire from tower A to material point p [m]: p + ∫ T/EA dp,
    with ∫ T dp = [V·T + H²·asinh(V/H)]/(2·W0) per piece."""
    h, v_a = solution
    w0, ea = span.weight_n_per_m, span.axial_stiffness_n
    total = 0.0
    v = v_a
    q = 0.0
    for p_k, load in [*(lp for lp in loads if lp[0] < p_m), PointLoad(p_m, 0.0)]:
        v_end = v + w0 * (p_k - q)
        t0, t1 = math.hypot(h, v), math.hypot(h, v_end)
        total += (v_end * t1 - v * t0 + h * h * (math.asinh(v_end / h) - math.asinh(v / h))) / (
            2.0 * w0
        )
        v = v_end + load
        q = p_k
    return p_m + total / ea


# --- the unloaded catenary of the ledger, in material coordinates ------------------------------


def unstretched_arc_m(
    arc_m: float,
    start_slope_dy_dx: float,
    catenary_constant_m: float,
    tension_over_stiffness: float,
) -> float:
    """Unstretched length [m] of the first `arc_m` [m] of a catenary span, ∫ ds/(1 + T/EA).

    Along the catenary tanθ = t_A + s/c and T = H·√(1 + tan²θ); `tension_over_stiffness` is
    H/EA (0 for an inextensible wire, then the result is `arc_m` exactly). Gauss-Legendre
    quadrature (24 nodes) on the smooth integrand: exact to rounding for spans of real lines.
    """
    if tension_over_stiffness == 0.0 or arc_m == 0.0:
        return arc_m
    half = 0.5 * arc_m
    s = half * (_GAUSS_NODES + 1.0)
    t = start_slope_dy_dx + s / catenary_constant_m
    stretch = tension_over_stiffness * np.sqrt(1.0 + t * t)
    # ∫ ds/(1+k·√…) = s − ∫ k·√…/(1+k·√…) ds: integrate the small stretch part only
    return arc_m - half * float(np.dot(_GAUSS_WEIGHTS, stretch / (1.0 + stretch)))


def material_slope_sine(
    horizontal_tension_n: float, vertical_tension_n: float, axial_stiffness_n: float
) -> float:
    """dy/dp [-]: rise per unstretched metre of wire, (V/T)·(1 + T/EA)."""
    t = math.hypot(horizontal_tension_n, vertical_tension_n)
    return vertical_tension_n / t * (1.0 + t / axial_stiffness_n)


def load_travel_sine(
    horizontal_tension_n: float,
    vertical_tension_before_n: float,
    vertical_tension_after_n: float,
    axial_stiffness_n: float,
) -> float:
    """(1/P)·dΠ/dp_k [-]: the potential energy of load *and* wire gained per unstretched metre a
    load P moves along the wire, the shape re-settling in equilibrium.

    The material force at a kink (the jump of W0·y − T − T²/(2EA) across the load, which is
    constant between loads in equilibrium) gives dΠ/dp_k = (T_a − T_b)·(1 + (T_a + T_b)/(2EA));
    with T_a − T_b = P·(V_a + V_b)/(T_a + T_b) the 1/P is exact, and P → 0 gives
    `material_slope_sine`. It equals P·sin((θ_b + θ_a)/2)/cos((θ_a − θ_b)/2) for an
    inextensible wire: the traction that holds a wheel on its contact tangent, to O(kink²).
    """
    h = horizontal_tension_n
    v_b, v_a = vertical_tension_before_n, vertical_tension_after_n
    t_sum = math.hypot(h, v_b) + math.hypot(h, v_a)
    return (v_a + v_b) / t_sum * (1.0 + 0.5 * t_sum / axial_stiffness_n)
