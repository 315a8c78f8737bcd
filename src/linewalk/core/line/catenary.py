"""Catenary geometry of one span of ground wire, as pure functions of floats.

A span hangs between attachment points (0, h_A) and (L, h_B); x [m] is the horizontal distance
from tower A, the robot travels from A to B. With catenary constant c = H / w [m] (horizontal
tension over wire weight per metre) the wire is

    y(x) = y_0 + c·(cosh((x − x_0)/c) − 1),
    x_0  = L/2 − c·asinh((h_B − h_A) / (2·c·sinh(L/(2c)))),

dy/dx = sinh((x − x_0)/c) and ds = cosh((x − x_0)/c)·dx. The vertex x_0 may lie outside [0, L]
(a monotonic span); every formula here holds unchanged then.

Model limits: the wire is a perfectly flexible, inextensible catenary under its own weight only.
The robot's own weight (a point load that kinks the wire under it, ≈ 17 % of a 400 m span's wire
weight) is ignored, as are wind, ice and insulator-string swing.

Scalar functions use `math` (they run in the simulation loop); the `*s_m` / `*s_rad` plural
variants take numpy arrays for plotting and tests.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from linewalk.core.units import GRAVITY_M_PER_S2


def catenary_constant_from_weight_m(
    horizontal_tension_n: float, wire_weight_n_per_m: float
) -> float:
    """Catenary constant c = H / w [m] from horizontal tension H [N] and wire weight w [N/m]."""
    return horizontal_tension_n / wire_weight_n_per_m


def catenary_constant_from_mass_m(horizontal_tension_n: float, wire_mass_kg_per_m: float) -> float:
    """Catenary constant c = H / (m·g) [m] from tension H [N] and wire mass m [kg/m].

    g is standard gravity, `linewalk.core.units.GRAVITY_M_PER_S2` [m/s²].
    """
    return horizontal_tension_n / (wire_mass_kg_per_m * GRAVITY_M_PER_S2)


def span_vertex_x_m(
    horizontal_length_m: float,
    start_elevation_m: float,
    end_elevation_m: float,
    catenary_constant_m: float,
) -> float:
    """Horizontal position x_0 [m] of the catenary's vertex, measured from tower A.

    May be negative (span rises all the way) or beyond L (span falls all the way).
    """
    c = catenary_constant_m
    half = horizontal_length_m / (2.0 * c)
    rise = end_elevation_m - start_elevation_m
    return 0.5 * horizontal_length_m - c * math.asinh(rise / (2.0 * c * math.sinh(half)))


def tower_slopes_deg(
    horizontal_length_m: float, height_difference_m: float, catenary_constant_m: float
) -> tuple[float, float]:
    """The wire's slope angle at tower A and at tower B [°], > 0 rising toward B, of a span of
    horizontal length L [m] rising ``height_difference_m`` [m] from A to B.

    sinh overflows past L/c ≈ 1420: :func:`slopes_within` where L/c may be that large.
    """
    c = catenary_constant_m
    x0 = span_vertex_x_m(horizontal_length_m, 0.0, height_difference_m, c)
    return (
        math.degrees(slope_angle_rad(0.0, x0, c)),
        math.degrees(slope_angle_rad(horizontal_length_m, x0, c)),
    )


def slopes_within(
    horizontal_length_m: float,
    height_difference_m: float,
    catenary_constant_m: float,
    bound_deg: float,
) -> tuple[bool, float]:
    """(whether the wire's slope at both towers is within ±``bound_deg``, the steepest tower
    slope [°], ``math.inf`` where L/c is too large to evaluate the catenary: past 700, where
    sinh nears its overflow at about 710 and the wire is vertical to the last digit anyway).

    The wire turns by L/c in the hyperbolic angle between its towers, so if L/c exceeds
    2·asinh(tan(bound)) one tower's slope is beyond the bound whatever the height difference.
    """
    ratio = horizontal_length_m / catenary_constant_m
    if not ratio <= 700.0:
        return False, math.inf
    steepest = max(
        map(abs, tower_slopes_deg(horizontal_length_m, height_difference_m, catenary_constant_m))
    )
    reach = 2.0 * math.asinh(math.tan(math.radians(bound_deg)))
    return ratio <= reach and steepest <= bound_deg + 1e-9, steepest


def vertex_elevation_m(
    start_elevation_m: float, vertex_x_m: float, catenary_constant_m: float
) -> float:
    """Elevation y_0 [m] of the vertex; the span's lowest point if x_0 lies in [0, L]."""
    c = catenary_constant_m
    return start_elevation_m - c * (math.cosh(vertex_x_m / c) - 1.0)


def elevation_m(
    x_m: float, start_elevation_m: float, vertex_x_m: float, catenary_constant_m: float
) -> float:
    """Wire elevation y(x) [m] at horizontal distance x [m] from tower A.

    Written as h_A + 2c·sinh((x − 2x_0)/(2c))·sinh(x/(2c)) (= h_A + c·(cosh((x−x_0)/c) −
    cosh(x_0/c))), which is free of cancellation and gives y(0) = h_A exactly.
    """
    c = catenary_constant_m
    return start_elevation_m + 2.0 * c * math.sinh(
        (x_m - 2.0 * vertex_x_m) / (2.0 * c)
    ) * math.sinh(x_m / (2.0 * c))


def slope_dy_dx(x_m: float, vertex_x_m: float, catenary_constant_m: float) -> float:
    """Slope dy/dx [-] of the wire at x [m]; positive where it rises toward tower B."""
    return math.sinh((x_m - vertex_x_m) / catenary_constant_m)


def slope_angle_rad(x_m: float, vertex_x_m: float, catenary_constant_m: float) -> float:
    """Slope angle θ = atan(dy/dx) [rad] at x [m]; positive where the wire rises toward B."""
    return math.atan(math.sinh((x_m - vertex_x_m) / catenary_constant_m))


def arc_length_m(x_m: float, vertex_x_m: float, catenary_constant_m: float) -> float:
    """Arc length s(x) [m] along the wire from tower A (x = 0) to x [m].

    s = c·(sinh((x − x_0)/c) − sinh(−x_0/c)), evaluated as 2c·cosh((x − 2x_0)/(2c))·sinh(x/(2c)).
    """
    c = catenary_constant_m
    return 2.0 * c * math.cosh((x_m - 2.0 * vertex_x_m) / (2.0 * c)) * math.sinh(x_m / (2.0 * c))


def horizontal_at_arc_m(arc_m: float, vertex_x_m: float, catenary_constant_m: float) -> float:
    """Exact inverse of `arc_length_m`: x [m] reached after arc length s [m] from tower A."""
    c = catenary_constant_m
    return vertex_x_m + c * math.asinh(arc_m / c - math.sinh(vertex_x_m / c))


def point_at_arc(
    arc_m: float, start_elevation_m: float, vertex_x_m: float, catenary_constant_m: float
) -> tuple[float, float, float]:
    """(x [m], elevation [m], slope angle [rad]) after arc length s [m] from tower A.

    The fast path for the simulation loop: tanθ = s/c − sinh(x_0/c) directly, and the elevation
    from h_A + s·(t + t_A)/(√(1+t²) + √(1+t_A²)), which avoids the cosh difference.
    """
    c = catenary_constant_m
    t_start = -math.sinh(vertex_x_m / c)
    t = t_start + arc_m / c
    x = vertex_x_m + c * math.asinh(t)
    rise = arc_m * (t + t_start) / (math.sqrt(1.0 + t * t) + math.sqrt(1.0 + t_start * t_start))
    return x, start_elevation_m + rise, math.atan(t)


def downhill_uphill_arc_m(
    horizontal_length_m: float, vertex_x_m: float, catenary_constant_m: float
) -> tuple[float, float]:
    """(downhill, uphill) arc lengths [m] of a span travelled from tower A to tower B.

    The wire falls until the vertex and rises after it; with the vertex outside [0, L] one of the
    two is 0 and the other the whole span.
    """
    total = arc_length_m(horizontal_length_m, vertex_x_m, catenary_constant_m)
    turn_x = min(max(vertex_x_m, 0.0), horizontal_length_m)
    downhill = arc_length_m(turn_x, vertex_x_m, catenary_constant_m)
    return downhill, total - downhill


# --- numpy variants (plotting, tests) -----------------------------------------------------------


def elevations_m(
    x_m: ArrayLike,
    start_elevation_m: ArrayLike,
    vertex_x_m: ArrayLike,
    catenary_constant_m: ArrayLike,
) -> NDArray[np.float64]:
    """Vectorised `elevation_m`: elevations [m] at horizontal distances x [m] from tower A."""
    x = np.asarray(x_m, dtype=float)
    x0 = np.asarray(vertex_x_m, dtype=float)
    c = np.asarray(catenary_constant_m, dtype=float)
    rise = 2.0 * c * np.sinh((x - 2.0 * x0) / (2.0 * c)) * np.sinh(x / (2.0 * c))
    return np.asarray(start_elevation_m, dtype=float) + rise


def slope_angles_rad(
    x_m: ArrayLike, vertex_x_m: ArrayLike, catenary_constant_m: ArrayLike
) -> NDArray[np.float64]:
    """Vectorised `slope_angle_rad`: slope angles [rad] at x [m]."""
    x = np.asarray(x_m, dtype=float)
    x0 = np.asarray(vertex_x_m, dtype=float)
    c = np.asarray(catenary_constant_m, dtype=float)
    return np.asarray(np.arctan(np.sinh((x - x0) / c)), dtype=float)


def arc_lengths_m(
    x_m: ArrayLike, vertex_x_m: ArrayLike, catenary_constant_m: ArrayLike
) -> NDArray[np.float64]:
    """Vectorised `arc_length_m`: arc lengths [m] from tower A to x [m]."""
    x = np.asarray(x_m, dtype=float)
    x0 = np.asarray(vertex_x_m, dtype=float)
    c = np.asarray(catenary_constant_m, dtype=float)
    return np.asarray(2.0 * c * np.cosh((x - 2.0 * x0) / (2.0 * c)) * np.sinh(x / (2.0 * c)))


def horizontals_at_arc_m(
    arc_m: ArrayLike, vertex_x_m: ArrayLike, catenary_constant_m: ArrayLike
) -> NDArray[np.float64]:
    """Vectorised `horizontal_at_arc_m`: x [m] after arc lengths s [m] from tower A."""
    s = np.asarray(arc_m, dtype=float)
    x0 = np.asarray(vertex_x_m, dtype=float)
    c = np.asarray(catenary_constant_m, dtype=float)
    return np.asarray(x0 + c * np.arcsinh(s / c - np.sinh(x0 / c)), dtype=float)
