"""The speed envelope's map: the means of braking or driving, the stretches that need them, and the
segment-by-segment map the supervisor consults (:mod:`linewalk.control.safety.envelope`, whose
docstring describes how it is built)."""

from __future__ import annotations

import dataclasses
import enum
import math
from bisect import bisect_right
from dataclasses import dataclass, field
from typing import Any

import numpy as np


class Means(enum.IntEnum):
    """The means a segment needs, mildest first (the order of escalation)."""

    NOMINAL = 0
    ABOVE_RATING = 1
    POWERED_BRAKING = 2
    BEYOND = 3


MEANS_NAMES = {
    Means.NOMINAL: "nominal",
    Means.ABOVE_RATING: "above_rating",
    Means.POWERED_BRAKING: "powered_braking",
    Means.BEYOND: "cannot_proceed",
}


@dataclass(frozen=True, slots=True)
class Stretch:
    """A run of consecutive segments needing the same means (see :meth:`EnvelopeMap.stretches`)."""

    start_m: float
    end_m: float
    span_index: int
    means: Means
    braking: bool  # a descent in braking (else servo drive)
    steepest_slope_deg: float  # signed, the largest magnitude on the stretch
    need_n: float  # the largest force needed (braking on descents, drive on climbs)
    nominal_n: float  # what each means gives where the need is largest
    unpowered_n: float
    servo_n: float
    speed_m_per_s: float
    #: the bound on the windings the means was taken at [°C] (NaN: their limit), and from which
    #: winding temperature unpowered braking no longer holds where the need is largest
    winding_bound_c: float = math.nan
    powered_from_c: float = math.inf

    @property
    def _schedule(self) -> str:
        """The temperature schedule in words ("" where it does not decide the means)."""
        if not (math.isfinite(self.powered_from_c) and math.isfinite(self.winding_bound_c)):
            return ""
        return (
            f"; unpowered braking holds with the windings below {self.powered_from_c:.0f} °C, "
            f"their bound here {self.winding_bound_c:.0f} °C"
        )

    @property
    def reason(self) -> str:
        slope = f"{abs(self.steepest_slope_deg):.1f}°"
        v = f"{self.speed_m_per_s:.2f} m/s"
        if not self.braking:
            return (
                f"climb of {slope} needs {self.need_n:.0f} N of drive at {v}; the servo "
                f"amplifiers give at most {self.servo_n:.0f} N"
            )
        need = f"descent of {slope} needs {self.need_n:.0f} N of braking at {v}"
        if self.means is Means.BEYOND:
            return f"{need}; the servo amplifiers (or adhesion) give at most {self.servo_n:.0f} N"
        if self.means is Means.POWERED_BRAKING:
            return (
                f"{need}; unpowered braking gives at most {self.unpowered_n:.0f} N "
                f"(servo: {self.servo_n:.0f} N) with the windings at their limit" + self._schedule
            )
        return (
            f"{need}; within the continuous rating {self.nominal_n:.0f} N, beyond it up "
            f"to {self.unpowered_n:.0f} N with the windings at their limit" + self._schedule
        )


@dataclass(frozen=True)
class EnvelopeMap:
    """Per segment: geometry, reference speed, the force needed and what each means gives."""

    start_m: np.ndarray
    end_m: np.ndarray
    span_index: np.ndarray  # int
    slope_angle_rad: np.ndarray  # the segment's steepest (where its need is largest)
    speed_m_per_s: np.ndarray  # the reference speed on the segment
    braking: np.ndarray  # bool: a descent the strategies brake on (unpowered)
    need_n: np.ndarray  # braking force (> 0) on braking segments, drive force on the others
    nominal_n: np.ndarray
    unpowered_n: np.ndarray
    servo_n: np.ndarray  # servo braking (braking segments) or drive (others) capacity
    means: np.ndarray  # int (Means)
    stop_deceleration_m_per_s2: np.ndarray  # what servo braking can add to slow down here
    return_energy_j: (
        np.ndarray
    )  # battery energy to drive back from the segment's end to its span's first tower
    next_beyond_index: np.ndarray  # int: the first BEYOND segment at or after this one (n: none)
    approach_deceleration_m_per_s2: np.ndarray  # the least stop deceleration from here to it
    # the temperature schedule (issue 24 item 2): the means with both windings at their limit,
    # the winding temperature [°C] from which unpowered braking no longer holds the segment
    # (inf: it holds at the limit; -inf: not even at the ambient), the means where it holds,
    # and the bound on the windings each segment's ``means`` was taken at (NaN: the limit)
    limit_means: np.ndarray  # int (Means)
    powered_from_c: np.ndarray
    unpowered_means: np.ndarray  # int (Means)
    winding_bound_c: np.ndarray

    # plain-list copies for the per-step lookups (a numpy call per scalar costs more than the
    # lookup itself: the supervisor asks several times a step)
    _lists: dict[str, list[Any]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self,
            "_lists",
            {
                name: getattr(self, name).tolist()
                for name in (
                    "start_m",
                    "end_m",
                    "means",
                    "next_beyond_index",
                    "return_energy_j",
                    "span_index",
                    "speed_m_per_s",
                    "braking",
                    "approach_deceleration_m_per_s2",
                    "limit_means",
                    "powered_from_c",
                    "unpowered_means",
                )
            },
        )

    def means_at(self, k: int, winding_c: float) -> int:
        """Segment ``k``'s means with the windings at most ``winding_c`` [°C] (NaN: unknown,
        the limit's means): powered braking only from its ``powered_from_c`` up."""
        limit: int = self._lists["limit_means"][k]
        if limit == Means.POWERED_BRAKING and winding_c < self._lists["powered_from_c"][k]:
            cool: int = self._lists["unpowered_means"][k]
            return cool
        return limit

    def scheduled(self, winding_bound_c: np.ndarray) -> EnvelopeMap:
        """The map with each segment's means taken at its bound on the windings
        ``winding_bound_c`` [°C] (NaN: the limit), which it records."""
        bound = np.asarray(winding_bound_c, dtype=float)
        if bound.shape != self.limit_means.shape:
            raise ValueError(
                f"winding_bound_c: {bound.shape[0] if bound.ndim else 0} values for an "
                f"envelope of {len(self.limit_means)} segments; expected one per segment"
            )
        cool = (self.limit_means == Means.POWERED_BRAKING) & (bound < self.powered_from_c)
        means = np.where(cool, self.unpowered_means, self.limit_means)
        return dataclasses.replace(self, means=means, winding_bound_c=bound.copy())

    def index_at(self, position_m: float) -> int:
        start = self._lists["start_m"]
        return min(max(bisect_right(start, position_m) - 1, 0), len(start) - 1)

    def reference_at(self, k: int) -> tuple[float, bool]:
        """(reference speed [m/s], braking) of segment ``k``."""
        return self._lists["speed_m_per_s"][k], self._lists["braking"][k]

    def worst(
        self, from_m: float, to_m: float, winding_c: float | None = None
    ) -> tuple[Means, int]:
        """The most demanding means on [from_m, to_m] and the first segment needing it;
        ``winding_c``: with the windings at most this [°C] (:meth:`means_at`; None: the
        means the map records)."""
        a, b = self.index_at(from_m), self.index_at(max(to_m, from_m))
        if winding_c is None:
            window = self._lists["means"][a : b + 1]
        else:
            window = [self.means_at(k, winding_c) for k in range(a, b + 1)]
        top = max(window)
        return Means(top), a + window.index(top)

    def next_beyond(self, position_m: float) -> int | None:
        """Index of the first BEYOND segment at or after ``position_m`` (None if none)."""
        j: int = self._lists["next_beyond_index"][self.index_at(position_m)]
        return None if j >= len(self._lists["start_m"]) else j

    def approach_deceleration_at(self, k: int) -> float:
        """The least stop deceleration from segment ``k`` to the next BEYOND one [m/s²]."""
        return float(self._lists["approach_deceleration_m_per_s2"][k])

    def return_energy_at_j(self, position_m: float) -> float:
        """Battery energy to drive back from ``position_m`` to the span's first tower [J]."""
        k = self.index_at(position_m)
        back, span = self._lists["return_energy_j"], self._lists["span_index"]
        before = back[k - 1] if k > 0 and span[k - 1] == span[k] else 0.0
        start, end = self._lists["start_m"][k], self._lists["end_m"][k]
        frac = min(max((position_m - start) / (end - start), 0.0), 1.0) if end > start else 1.0
        return float(before + frac * (back[k] - before))

    def stretches(self, least: Means = Means.ABOVE_RATING) -> list[Stretch]:
        """Runs of segments needing ``least`` or more, split where the means or span changes."""
        out: list[Stretch] = []
        n = len(self.start_m)
        k = 0
        while k < n:
            m = Means(int(self.means[k]))
            if m < least:
                k += 1
                continue
            j = k
            while (
                j + 1 < n
                and self.means[j + 1] == m
                and self.span_index[j + 1] == self.span_index[k]
                and self.braking[j + 1] == self.braking[k]
            ):
                j += 1
            idx = k + int(np.argmax(self.need_n[k : j + 1]))
            steep = k + int(np.argmax(np.abs(self.slope_angle_rad[k : j + 1])))
            bounds = self.winding_bound_c[k : j + 1]
            # the limit (NaN) where any of its segments was not bounded better
            bound = math.nan if np.isnan(bounds).any() else float(np.max(bounds))
            out.append(
                Stretch(
                    float(self.start_m[k]),
                    float(self.end_m[j]),
                    int(self.span_index[k]),
                    m,
                    bool(self.braking[k]),
                    math.degrees(float(self.slope_angle_rad[steep])),
                    float(self.need_n[idx]),
                    float(self.nominal_n[idx]),
                    float(self.unpowered_n[idx]),
                    float(self.servo_n[idx]),
                    float(self.speed_m_per_s[idx]),
                    bound,
                    float(self.powered_from_c[idx]),
                )
            )
            k = j + 1
        return out
