"""One span's unloaded wire with its ledger constants, and one piece of a span's table (cubic
splines over the robot's position). Split out of :mod:`linewalk.core.line.loaded.line`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from linewalk.core.line import catenary
from linewalk.core.line.loaded import elastic
from linewalk.core.line.loaded.contact import (
    COLUMN,
    FAST,
)
from linewalk.core.line.loaded.elastic import ElasticSpan, SpanSolution
from linewalk.core.line.section import LineSection, Span
from linewalk.core.params.records import WireParams


@dataclass(frozen=True)
class SpanWire:
    """One span of the ledger with its elastic wire and unloaded solution."""

    span: Span
    unloaded_tension_n: float  # H0 = c·w, the ledger's
    stiffness_n: float  # EA
    elastic: ElasticSpan
    unloaded: SpanSolution

    @property
    def start_slope(self) -> float:
        return -math.sinh(self.span.vertex_x_m / self.span.catenary_constant_m)

    def material_m(self, local_arc_m: float) -> float:
        """Material coordinate p [m] of the ledger point `local_arc_m` [m] from tower A."""
        return elastic.unstretched_arc_m(
            local_arc_m,
            self.start_slope,
            self.span.catenary_constant_m,
            self.unloaded_tension_n / self.stiffness_n,
        )

    def stretch_ratio(self, local_arc_m: float) -> float:
        """ds/dp = 1 + T0/EA on the ledger's catenary at `local_arc_m` [m]."""
        t = self.start_slope + local_arc_m / self.span.catenary_constant_m
        return 1.0 + self.unloaded_tension_n * math.sqrt(1.0 + t * t) / self.stiffness_n

    def ledger_point(self, local_arc_m: float) -> tuple[float, float, float]:
        """(x from tower A [m], elevation [m], slope [rad]) of the ledger's catenary."""
        s = self.span
        return catenary.point_at_arc(
            local_arc_m, s.start_elevation_m, s.vertex_x_m, s.catenary_constant_m
        )


def span_wires(line: LineSection, wire: WireParams) -> tuple[SpanWire, ...]:
    """Each span's elastic wire: L0 = ∫ds/(1 + T0/EA) over the ledger's catenary at
    H0 = c·w, weight per unstretched metre W0 = w·S/L0 (the ledger's wire weight w·S)."""
    out = []
    w = wire.weight_n_per_m
    ea = wire.axial_stiffness_n
    for span in line.spans:
        h0 = span.catenary_constant_m * w
        start_slope = -math.sinh(span.vertex_x_m / span.catenary_constant_m)
        l0 = elastic.unstretched_arc_m(
            span.arc_length_m, start_slope, span.catenary_constant_m, h0 / ea
        )
        model = ElasticSpan(
            span.horizontal_length_m,
            span.end_elevation_m - span.start_elevation_m,
            l0,
            w * span.arc_length_m / l0,
            ea,
        )
        unloaded = elastic.solve_span(model, (), SpanSolution(h0, h0 * start_slope))
        out.append(SpanWire(span, h0, ea, model, unloaded))
    return tuple(out)


class Piece:
    """A stretch of robot positions with a fixed assignment of wheels to spans."""

    def __init__(
        self, start_m: float, end_m: float, rear_span: int | None, front_span: int | None
    ) -> None:
        self.start_m = start_m
        self.end_m = end_m
        self.rear_span = rear_span
        self.front_span = front_span
        self.knots: NDArray[np.float64] = np.empty(0)
        self.knots_list: list[float] = []
        self.coefficients: NDArray[np.float64] = np.empty(0)  # (4, n, fields)
        self.fast: list[float] = []
        #: per interval: front and rear contact slope, tension, wire energy (4 cubics each)
        self.fast_wheels: list[float] = []
        self.inverse_step = 0.0
        self.count = 0

    def set_spline(self, knots: NDArray[np.float64], values: NDArray[np.float64]) -> None:
        spline = CubicSpline(knots, values, axis=0)
        self.knots = knots
        self.knots_list = knots.tolist()
        self.coefficients = np.asarray(spline.c)
        self.count = len(knots) - 1
        self.inverse_step = self.count / (self.end_m - self.start_m)
        cols = [COLUMN[name] for name in FAST]
        fast = self.coefficients[:, :, cols]  # (4, n, 3)
        self.fast = np.transpose(fast, (1, 2, 0)).ravel().tolist()  # interval, field, power
        c = self.coefficients
        col = COLUMN
        wheels = np.stack(
            [
                0.5
                * (c[:, :, col["front_delta_before_rad"]] + c[:, :, col["front_delta_after_rad"]]),
                0.5
                * (c[:, :, col["rear_delta_before_rad"]] + c[:, :, col["rear_delta_after_rad"]]),
                c[:, :, col["delta_tension_n"]],
                c[:, :, col["wire_gravity_energy_j"]] + c[:, :, col["wire_strain_energy_j"]],
            ],
            axis=2,
        )  # the spline of a mean (a sum) is the mean (the sum) of the splines
        self.fast_wheels = np.transpose(wheels, (1, 2, 0)).ravel().tolist()

    def interval(self, position_m: float) -> tuple[int, float]:
        k = int((position_m - self.start_m) * self.inverse_step)
        k = min(max(k, 0), self.count - 1)
        return k, position_m - float(self.knots[k])

    def values(self, position_m: float) -> NDArray[np.float64]:
        k, t = self.interval(position_m)
        c = self.coefficients[:, k, :]
        return ((c[0] * t + c[1]) * t + c[2]) * t + c[3]
