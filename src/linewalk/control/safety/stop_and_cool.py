"""Stop-and-cool supervisor: a separate module that consumes the temperature estimates.

The field robot of the paper stopped when a wheel motor's measured temperature reached 80 °C
(the encoder's limit is 85 °C) and resumed once it had cooled. A stop means braking to
standstill in servo mode (electrical braking alone cannot hold at zero speed), engaging the
clamp, and waiting with the motors off.

The stop rule is fixed; the resume rule is the hysteresis above, or earlier when a strategy
that knows the rest of the route says so (``early_resume``: the optimal strategy predicts the
temperatures to the end of the section and releases the stop once they stay below its limits,
:meth:`linewalk.control.optimal.OptimalController.may_resume`). A released stop that was
wrong costs another stop, never a limit: the stop rule still applies.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

from linewalk.core.event_details import COOLED, FLANGE_LIMIT, WINDING_LIMIT
from linewalk.core.interface import Measurement, WindingEstimate
from linewalk.core.params.safety import SafetyLimits


def upper_bound_c(estimate_c: float, std_k: float, k: float) -> float:
    """The estimate's upper confidence bound T̂ + k·σ [°C] (the estimate itself when the
    estimator states no finite σ)."""
    return estimate_c + k * std_k if math.isfinite(std_k) else estimate_c


class SafetyState(enum.Enum):
    RUN = "run"
    STOPPING = "stopping"
    HOLDING = "holding"


@dataclass(slots=True)
class SafetySupervisor:
    limits: SafetyLimits
    clamp_speed_m_per_s: float
    state: SafetyState = SafetyState.RUN
    reason: str = ""
    #: optional early release of a stop: (measurement, estimate) → why it may resume now, or
    #: "" to keep cooling; asked only while holding with every estimate finite and below the
    #: stop levels
    early_resume: Callable[[Measurement, WindingEstimate], str] | None = None
    #: why the last stop ended ("cooled": the hysteresis; otherwise early_resume's answer)
    resume_reason: str = ""

    def update(self, m: Measurement, est: WindingEstimate) -> SafetyState:
        flanges = (est.housing_front_c, est.housing_rear_c)
        lim = self.limits
        windings = (
            upper_bound_c(est.winding_front_c, est.winding_std_front_k, lim.winding_confidence_k),
            upper_bound_c(est.winding_rear_c, est.winding_std_rear_k, lim.winding_confidence_k),
        )
        if self.state is SafetyState.RUN:
            if max(flanges) >= lim.flange_stop_c:
                self.state, self.reason = SafetyState.STOPPING, FLANGE_LIMIT
            elif max(windings) >= lim.winding_stop_c or not all(map(math.isfinite, windings)):
                self.state, self.reason = SafetyState.STOPPING, WINDING_LIMIT
        elif self.state is SafetyState.STOPPING:
            if m.clamped:
                self.state = SafetyState.HOLDING
        elif self.state is SafetyState.HOLDING:
            if max(flanges) <= lim.flange_resume_c and max(windings) <= lim.winding_resume_c:
                self.state, self.reason, self.resume_reason = SafetyState.RUN, "", COOLED
            elif (
                self.early_resume is not None
                and all(map(math.isfinite, (*flanges, *windings)))
                and max(flanges) < lim.flange_stop_c
                and max(windings) < lim.winding_stop_c
            ):
                why = self.early_resume(m, est)
                if why:
                    self.state, self.reason, self.resume_reason = SafetyState.RUN, "", why
        return self.state
