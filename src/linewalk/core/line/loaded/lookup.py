"""The loaded line's table lookups as plain functions over one flat sequence of floats, written
once for both their callers: :class:`linewalk.core.line.loaded.line.LoadedLine` (on a Python list)
and the batch kernel (on a numpy array, :mod:`linewalk.running.batch.generate` compiles their source).

The table (`LoadedLine.lookup_table`) starts at index ``o`` of the sequence (0 in
`LoadedLine`; the kernel keeps it after a line's span rows) with a header of `HEADER` entries,
where each part starts (from ``o``), the ``H_`` offsets; then the parts:

* spans (right after the header): `SPAN_STRIDE` floats per span (the ``SP_`` offsets): the
  ledger's catenary (start arc, start elevation, vertex x, c, start horizontal, horizontal
  length, arc length, the slope's tangent at tower A) and its pieces (first, count);
* pieces: `PIECE_STRIDE` floats per piece (the ``PC_`` offsets), a span's pieces in order of
  position: start [m], intervals per metre, last interval, its first knot, its first interval
  (of the coefficient parts), the front and the rear wheel's span (−1: on the tower beyond the
  section's end);
* knots: each piece's knots [m], piece after piece;
* geometry: `GEOMETRY_STRIDE` coefficients per interval: the cubics (highest power first) of
  the change of elevation, horizontal position and slope at the reference point;
* wheels: `WHEEL_STRIDE` per interval: the cubics of the front and rear contact slopes'
  change, the change of the horizontal tension and the wire's stored energy.

A position's span index ``i`` is the caller's (`bisect_right` over the spans' starts, less
one); the position is within the section (the callers check).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from linewalk.core.line.catenary import point_at_arc

H_PIECES = 0
H_KNOTS = 1
H_GEOMETRY = 2
H_WHEELS = 3
H_END = 4
HEADER = 5

SP_START_ARC = 0
SP_START_ELEVATION = 1
SP_VERTEX_X = 2
SP_C = 3
SP_START_HORIZONTAL = 4
SP_HORIZONTAL_LENGTH = 5
SP_ARC_LENGTH = 6
SP_START_SLOPE = 7
SP_FIRST_PIECE = 8
SP_PIECES = 9
SPAN_STRIDE = 10

PC_START = 0
PC_INVERSE_STEP = 1
PC_LAST = 2
PC_FIRST_KNOT = 3
PC_FIRST_INTERVAL = 4
PC_FRONT_SPAN = 5
PC_REAR_SPAN = 6
PIECE_STRIDE = 7

#: coefficients per interval: 4 × (elevation, horizontal, slope)
GEOMETRY_STRIDE = 12
#: coefficients per interval: 4 × (front slope, rear slope, horizontal tension, wire energy)
WHEEL_STRIDE = 16


def cubic(cf: Sequence[float], j: int, t: float) -> float:
    """The cubic with coefficients ``cf[j:j + 4]`` (highest power first) at ``t``."""
    return ((cf[j] * t + cf[j + 1]) * t + cf[j + 2]) * t + cf[j + 3]


def piece_interval(
    tab: Sequence[float], o: int, i: int, position_m: float
) -> tuple[int, int, float]:
    """(piece's index in ``tab``, interval, t [m] from the interval's knot) of span ``i`` at
    ``position_m``: the last of the span's pieces starting at or before the position (the first
    if none does)."""
    b = o + HEADER + SPAN_STRIDE * i
    pieces = o + int(tab[o + H_PIECES])
    first = int(tab[b + SP_FIRST_PIECE])
    q = first + int(tab[b + SP_PIECES]) - 1
    while q > first and position_m < tab[pieces + PIECE_STRIDE * q + PC_START]:
        q -= 1
    r = pieces + PIECE_STRIDE * q
    k = int((position_m - tab[r + PC_START]) * tab[r + PC_INVERSE_STEP])
    last = int(tab[r + PC_LAST])
    if k > last:
        k = last
    elif k < 0:
        k = 0
    t = position_m - tab[o + int(tab[o + H_KNOTS]) + int(tab[r + PC_FIRST_KNOT]) + k]
    return r, int(tab[r + PC_FIRST_INTERVAL]) + k, t


def loaded_geometry(
    tab: Sequence[float], o: int, i: int, position_m: float
) -> tuple[int, float, float, float]:
    """(span index, elevation [m], slope [rad], horizontal [m]) of the robot's reference point
    on span ``i``: the ledger's point plus the table's change (`LoadedLine.geometry_at`)."""
    b = o + HEADER + SPAN_STRIDE * i
    x, elevation, angle = point_at_arc(
        position_m - tab[b + SP_START_ARC],
        tab[b + SP_START_ELEVATION],
        tab[b + SP_VERTEX_X],
        tab[b + SP_C],
    )
    _, n, t = piece_interval(tab, o, i, position_m)
    j = o + int(tab[o + H_GEOMETRY]) + GEOMETRY_STRIDE * n
    dy = cubic(tab, j, t)
    dx = cubic(tab, j + 4, t)
    da = cubic(tab, j + 8, t)
    x += dx
    length = tab[b + SP_HORIZONTAL_LENGTH]
    if x < 0.0:
        x = 0.0
    elif x > length:
        x = length
    return i, elevation + dy, angle + da, tab[b + SP_START_HORIZONTAL] + x


def ledger_slope_rad(
    tab: Sequence[float], o: int, nspan: int, span: int, arc_m: float, first: bool
) -> float:
    """The ledger's slope [rad] where a wheel at section position ``arc_m`` [m] on ``span`` is
    reported (``span`` < 0: on the first tower if ``first``, else on the last)."""
    if span < 0:
        b = o + HEADER + (0 if first else SPAN_STRIDE * (nspan - 1))
        local = 0.0 if first else tab[b + SP_ARC_LENGTH]
    else:
        b = o + HEADER + SPAN_STRIDE * span
        local = min(max(arc_m - tab[b + SP_START_ARC], 0.0), tab[b + SP_ARC_LENGTH])
    return math.atan(tab[b + SP_START_SLOPE] + local / tab[b + SP_C])


def loaded_wheel_slopes(
    tab: Sequence[float], o: int, nspan: int, i: int, position_m: float, half_m: float
) -> tuple[float, float]:
    """(front, rear) contact slopes [rad] with the wheels ``half_m`` [m] either side of the
    reference point on span ``i`` (`LoadedLine.wheel_slopes_at`)."""
    r, n, t = piece_interval(tab, o, i, position_m)
    j = o + int(tab[o + H_WHEELS]) + WHEEL_STRIDE * n
    front = cubic(tab, j, t)
    rear = cubic(tab, j + 4, t)
    return (
        ledger_slope_rad(tab, o, nspan, int(tab[r + PC_FRONT_SPAN]), position_m + half_m, False)
        + front,
        ledger_slope_rad(tab, o, nspan, int(tab[r + PC_REAR_SPAN]), position_m - half_m, True)
        + rear,
    )


def loaded_tension_change_n(tab: Sequence[float], o: int, i: int, position_m: float) -> float:
    """The change [N] of span ``i``'s horizontal tension with the reference point there."""
    _, n, t = piece_interval(tab, o, i, position_m)
    return cubic(tab, o + int(tab[o + H_WHEELS]) + WHEEL_STRIDE * n + 8, t)


def loaded_wire_energy(tab: Sequence[float], o: int, i: int, position_m: float) -> float:
    """Energy [J] the robot's weight stores in the wire with the reference point at
    ``position_m`` on span ``i`` (`LoadedLine.wire_energy_at`)."""
    _, n, t = piece_interval(tab, o, i, position_m)
    return cubic(tab, o + int(tab[o + H_WHEELS]) + WHEEL_STRIDE * n + 12, t)
