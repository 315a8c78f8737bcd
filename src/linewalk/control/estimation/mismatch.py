"""Say when the robot is not the model (issue 22 item 4): a test on the observer's flange
innovations, per motor.

With the thermal model right, the Kalman filter's normalised flange innovations
z = (y − ŷ)/√S have zero mean. A motor whose thermal resistances or capacities differ from the
datasheet's makes the filter correct its state the same way sample after sample: the
innovations keep a sign while the motor heats or cools. The test
(:class:`~linewalk.core.params.estimation.MismatchSettings`): the innovations' means over
batches of ``batch_s``, and over the last ``batches`` of them Student's t against the von
Neumann estimate of the batch means' spread (half the mean squared difference of neighbours,
which a slowly varying bias does not inflate); ``model_mismatch`` when |t| ≥ ``t_threshold``
and the mean bias is at least ``min_bias`` σ, once per motor and run.

A mismatch is not a sensor fault: the estimate goes on (the filter still tracks the flange),
the event warns that the winding estimate and the plans built on the datasheet may be off.
A motor the fault monitor has flagged is no longer tested (its samples are not used).
"""

from __future__ import annotations

import itertools
import math
from collections import deque

from linewalk.core.interface import ControlEvent
from linewalk.core.params.estimation import MismatchSettings
from linewalk.core.vocabulary import EventKind

MOTORS = ("front", "rear")


def batch_means_t(means: list[float] | deque[float]) -> float:
    """Student's t of the batch means' mean against their von Neumann spread (0 when the
    spread is zero)."""
    n = len(means)
    values = list(means)
    mean = sum(values) / n
    vn = sum((b - a) ** 2 for a, b in itertools.pairwise(values)) / (2.0 * (n - 1))
    if vn <= 0.0:
        return 0.0
    return mean / math.sqrt(vn / n)


def mismatch_detail(motor: str, bias: float, t: float, window_s: float) -> str:
    """The ``model_mismatch`` event's detail: which motor, which way, how strongly."""
    way = (
        "warmer than the model (more heat, a larger resistance or a smaller capacity)"
        if bias > 0.0
        else "cooler than the model (less heat, a smaller resistance or a larger capacity)"
    )
    return (
        f"{motor} motor: its flange reads {way} over the last {window_s:.0f} s: mean "
        f"innovation {bias:+.3f} σ, t = {t:.1f}; the estimate goes on, on a model that is "
        f"not this motor"
    )


class _MotorTest:
    """One motor's batches and its latched verdict."""

    def __init__(self, settings: MismatchSettings) -> None:
        self.settings = settings
        self.means: deque[float] = deque(maxlen=settings.batches)
        self.batch_start_s = math.nan
        self.total = 0.0
        self.count = 0
        self.raised = False

    def add(self, t_s: float, z: float) -> tuple[float, float] | None:
        """Fold in one normalised innovation; (mean bias, t) when a batch closes and the
        window is full, else None."""
        if not math.isfinite(self.batch_start_s):
            self.batch_start_s = t_s
        closed = None
        if t_s - self.batch_start_s >= self.settings.batch_s:
            if self.count >= self.settings.min_batch_samples:
                self.means.append(self.total / self.count)
                closed = self._verdict()
            self.batch_start_s, self.total, self.count = t_s, 0.0, 0
        self.total += z
        self.count += 1
        return closed

    def _verdict(self) -> tuple[float, float] | None:
        if len(self.means) < self.settings.batches:
            return None
        return sum(self.means) / len(self.means), batch_means_t(self.means)


class InnovationMismatchTest:
    """The test of both motors (fed by the observer with each flange sample it uses)."""

    def __init__(self, settings: MismatchSettings | None = None) -> None:
        self.settings = settings or MismatchSettings()
        self.tests = {motor: _MotorTest(self.settings) for motor in MOTORS}
        self.statistic = {motor: 0.0 for motor in MOTORS}
        """each motor's latest t (0 before its window is full)"""
        self._events: list[ControlEvent] = []

    def observe(
        self, motor: str, t_s: float, position_m: float, innovation_k: float, var_k2: float
    ) -> None:
        """One used flange sample's innovation y − ŷ [K] with its variance S [K²]."""
        if not (var_k2 > 0.0 and math.isfinite(innovation_k)):
            return
        test = self.tests[motor]
        verdict = test.add(t_s, innovation_k / math.sqrt(var_k2))
        if verdict is None:
            return
        bias, t = verdict
        self.statistic[motor] = t
        s = self.settings
        if test.raised or abs(t) < s.t_threshold or abs(bias) < s.min_bias:
            return
        test.raised = True
        window_s = s.batch_s * s.batches
        self._events.append(
            ControlEvent(
                EventKind.MODEL_MISMATCH,
                t_s,
                position_m,
                mismatch_detail(motor, bias, t, window_s),
                {"motor": motor, "mean_normalised_innovation": bias, "t_statistic": t},
            )
        )

    def pop_events(self) -> list[ControlEvent]:
        out = list(self._events)
        self._events.clear()
        return out
