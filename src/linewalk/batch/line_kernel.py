"""The line's geometry for the kernel: :meth:`linewalk.line.section.LineSection.geometry_at`
over a table of spans (one row per span, :mod:`.layout`'s ``L_`` columns), through the same
catenary function."""

from __future__ import annotations

from linewalk.batch.layout import (
    L_C,
    L_HORIZONTAL,
    L_START_ARC,
    L_START_ELEV,
    L_START_HORIZONTAL,
    L_VERTEX_X,
)
from linewalk.line.catenary import point_at_arc


def span_at(line, nspan, position):
    """bisect_right over the spans' start positions, less one (the span starting at a tower)."""
    lo = 0
    hi = nspan
    while lo < hi:
        mid = (lo + hi) // 2
        if position < line[mid, L_START_ARC]:
            hi = mid
        else:
            lo = mid + 1
    return lo - 1


def geometry_at(line, nspan, position):
    """(span index, elevation [m], slope angle [rad], horizontal [m]) at an arc position [m]."""
    i = span_at(line, nspan, position)
    x, elevation, angle = point_at_arc(
        position - line[i, L_START_ARC], line[i, L_START_ELEV], line[i, L_VERTEX_X], line[i, L_C]
    )
    x = min(max(x, 0.0), line[i, L_HORIZONTAL])
    return i, elevation, angle, line[i, L_START_HORIZONTAL] + x
