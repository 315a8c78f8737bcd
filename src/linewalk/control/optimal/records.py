"""What the allocator's predictor returns: a prediction over the route ahead, and the front
current's window on one braking segment."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple


@dataclass(frozen=True, slots=True)
class Prediction:
    max_difference_k: float  # max over the horizon of T_w1 − T_w2
    min_difference_k: float
    worst_upper_index: int  # segment where T_w1 − T_w2 is largest
    worst_lower_index: int
    max_winding_c: float  # the hotter of the two windings' predicted peaks [°C]
    max_housing_c: float
    max_before_k: float  # the same two over the segments where the offset acts
    min_before_k: float
    #: each motor's predicted peak excess over its thermal limits (winding and housing, the
    #: larger of the two) [K]; < 0 while both stay below them
    thermal_excess_front_k: float = -math.inf
    thermal_excess_rear_k: float = -math.inf


class SegmentWindow(NamedTuple):
    """The front current's window on one braking segment and what bounds it."""

    mpp_a: float  # the maximum-power current I_mpp [A]
    lower_a: float  # the least front current (the rear saturated) [A]
    upper_a: float  # the front's hard limits [A]
    rear_peak_a: float  # the rear chopper's peak current [A]
    rear_mean_cap_a: float  # the rear's largest mean current [A]
    upper_binding: str  # the name of the upper limit
    lower_binding: str
