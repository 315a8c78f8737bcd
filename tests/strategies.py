"""Hypothesis strategies for generated lines, robots and ambients (tests only).

They draw the plain data of :mod:`linewalk.core.line.generate` directly, so that a failing case
shrinks to few, short, gentle spans and a robot close to the default."""

from __future__ import annotations

import math

from hypothesis import assume
from hypothesis import strategies as st

from linewalk.core.line import generate as gen


@st.composite
def spans(draw: st.DrawFn) -> gen.SpanDraw:
    length = draw(st.floats(*gen.SPAN_LENGTH_RANGE_M, allow_nan=False))
    c = draw(st.floats(*gen.CATENARY_CONSTANT_RANGE_M, allow_nan=False))
    ratio = draw(
        st.floats(
            -gen.MAX_HEIGHT_DIFFERENCE_RATIO, gen.MAX_HEIGHT_DIFFERENCE_RATIO, allow_nan=False
        )
    )
    span = gen.SpanDraw(length, ratio * length, c)
    assume(not span.problems())
    return span


def lines(
    min_spans: int = gen.SPAN_COUNT_RANGE[0], max_spans: int = gen.SPAN_COUNT_RANGE[1]
) -> st.SearchStrategy[list[gen.SpanDraw]]:
    return st.lists(spans(), min_size=min_spans, max_size=max_spans)


@st.composite
def robot_draws(draw: st.DrawFn) -> dict[str, float]:
    """Keyword arguments of :func:`linewalk.core.line.generate.robot_variant`."""
    out = {}
    for name, (lo, hi) in gen.ROBOT_RANGES.items():
        value = draw(st.floats(lo, hi, allow_nan=False))
        assert math.isfinite(value)
        out[name] = value
    return out


ambients = st.floats(*gen.AMBIENT_RANGE_C, allow_nan=False)
