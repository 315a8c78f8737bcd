"""Short runs of a missing input bridged: a telemetry row that lost one cell need not cut the
log (:mod:`linewalk.running.calibrate.signals`); longer runs do
(:mod:`linewalk.running.calibrate.segments`)."""

from __future__ import annotations

import numpy as np

#: a run of at most this many rows of a missing input between two known ones is interpolated
#: in time (a dropped telemetry cell); a longer one cuts the log
#: (:mod:`linewalk.running.calibrate.segments`)
BRIDGE_ROWS = 2
#: the inputs bridged (with the currents): not the readings, a missing reading is no residual
BRIDGED = ("position_m", "speed_m_per_s", "ambient_temperature_c", "rear_duty")


def bridge_short_runs(values: np.ndarray, time_s: np.ndarray) -> tuple[np.ndarray, int]:
    """``values`` with each run of at most :data:`BRIDGE_ROWS` NaN rows between two finite
    ones interpolated linearly in time, and how many rows were filled."""
    bad = ~np.isfinite(values)
    if not bad.any():
        return values, 0
    out = values.copy()
    filled = 0
    k, n = 0, len(values)
    while k < n:
        if not bad[k]:
            k += 1
            continue
        end = k
        while end < n and bad[end]:
            end += 1
        if k > 0 and end < n and end - k <= BRIDGE_ROWS:
            t0, t1 = time_s[k - 1], time_s[end]
            w = (time_s[k:end] - t0) / (t1 - t0)
            out[k:end] = values[k - 1] + w * (values[end] - values[k - 1])
            filled += end - k
        k = end
    return out, filled
