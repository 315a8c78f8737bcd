"""The line's geometry for the kernel: :meth:`linewalk.core.line.section.LineSection.geometry_at`
over a table of spans (one row per span, :mod:`.layout`'s ``L_`` columns), through the same
catenary function; on a loaded line (``L_LOADED``) the geometry, the wheels' slopes and the
wire's energy of :class:`linewalk.core.line.loaded.line.LoadedLine`, through the same lookups
(:mod:`linewalk.core.line.loaded.lookup`).

``line`` is a scenario's line: one 2-D array, a row per span (``L_`` columns); on a loaded
line the rows after the spans hold the loaded table (:attr:`LoadedLine.lookup_table`), read as
one flat run of floats from the index in the first span's row (``L_TABLE``). One array, not a
tuple of them, and one view of it, not one per part of the table: the loop hands the line down
through every call of a step, and a tuple of six arrays cost ≈ 200 ns a step on the unloaded
wire, five views ≈ 150 ns a step on the loaded one."""

from __future__ import annotations

import math

from linewalk.core.line.catenary import point_at_arc
from linewalk.core.line.loaded.lookup import (
    loaded_geometry,
    loaded_wheel_slopes,
    loaded_wire_energy,
)
from linewalk.running.batch.layout import (
    L_C,
    L_HALF_WHEELBASE,
    L_HORIZONTAL,
    L_LOADED,
    L_START_ARC,
    L_START_ELEV,
    L_START_HORIZONTAL,
    L_TABLE,
    L_VERTEX_X,
    X_GM0_ELEV,
    X_GM0_HOR,
    X_GM0_Q,
    X_GM0_SLOPE,
    X_GM0_SPAN,
    X_GM1_ELEV,
    X_GM1_HOR,
    X_GM1_Q,
    X_GM1_SLOPE,
    X_GM1_SPAN,
)


def bisect_right_column(table, n, column, value):
    """``bisect.bisect_right`` over the ascending ``table[:n, column]``."""
    lo = 0
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if value < table[mid, column]:
            hi = mid
        else:
            lo = mid + 1
    return lo


def span_at(table, nspan, position):
    """bisect_right over the spans' start positions, less one (the span starting at a tower)."""
    return bisect_right_column(table, nspan, L_START_ARC, position) - 1


def geometry_at(line, nspan, position):
    """(span index, elevation [m], slope angle [rad], horizontal [m]) at an arc position [m]."""
    i = span_at(line, nspan, position)
    if line[0, L_LOADED] != 0.0:
        return loaded_geometry(line.reshape(line.size), int(line[0, L_TABLE]), i, position)
    x, elevation, angle = point_at_arc(
        position - line[i, L_START_ARC], line[i, L_START_ELEV], line[i, L_VERTEX_X], line[i, L_C]
    )
    x = min(max(x, 0.0), line[i, L_HORIZONTAL])
    return i, elevation, angle, line[i, L_START_HORIZONTAL] + x


def wheel_slopes(line, nspan, i, position, slope):
    """LineSection.wheel_slopes_at: (front, rear) contact slopes [rad] at a position on span i
    whose slope (its geometry's) is ``slope``: both that slope on the ledger's catenary."""
    if line[0, L_LOADED] != 0.0:
        tab = line.reshape(line.size)
        o = int(line[0, L_TABLE])
        return loaded_wheel_slopes(tab, o, nspan, i, position, line[0, L_HALF_WHEELBASE])
    return slope, slope


def wire_energy(line, i, position):
    """LineSection.wire_energy_at: the energy [J] the robot's weight stores in the wire at a
    position on span i (0 on the ledger's catenary)."""
    if line[0, L_LOADED] != 0.0:
        return loaded_wire_energy(line.reshape(line.size), int(line[0, L_TABLE]), i, position)
    return 0.0


def forget_geometry(x):
    """Empty :func:`geometry_kept`'s two entries (NaN matches no position)."""
    x[X_GM0_Q] = math.nan
    x[X_GM1_Q] = math.nan


def geometry_kept(x, line, nspan, position):
    """:func:`geometry_at`, its two last answers kept in the state row: the loop asks twice
    for the same position (the controller's preview and the plant's mid-step point, and a held
    robot's position step after step); a kept answer is the same numbers."""
    if position == x[X_GM0_Q]:
        return int(x[X_GM0_SPAN]), x[X_GM0_ELEV], x[X_GM0_SLOPE], x[X_GM0_HOR]
    if position == x[X_GM1_Q]:
        return int(x[X_GM1_SPAN]), x[X_GM1_ELEV], x[X_GM1_SLOPE], x[X_GM1_HOR]
    i, elevation, angle, horizontal = geometry_at(line, nspan, position)
    x[X_GM1_Q] = x[X_GM0_Q]
    x[X_GM1_SPAN] = x[X_GM0_SPAN]
    x[X_GM1_ELEV] = x[X_GM0_ELEV]
    x[X_GM1_SLOPE] = x[X_GM0_SLOPE]
    x[X_GM1_HOR] = x[X_GM0_HOR]
    x[X_GM0_Q] = position
    x[X_GM0_SPAN] = i
    x[X_GM0_ELEV] = elevation
    x[X_GM0_SLOPE] = angle
    x[X_GM0_HOR] = horizontal
    return i, elevation, angle, horizontal
