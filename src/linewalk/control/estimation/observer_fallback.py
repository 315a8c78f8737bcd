"""The observer's rollback when a flange sensor is found faulted (:mod:`linewalk.control.estimation.observer`):
back to the last state known to be good, then the model alone through the inputs since."""

from __future__ import annotations

import math
from collections import deque
from typing import Any

from linewalk.control.estimation.motor_filter import MotorFilter


def rollback(
    history: deque[Any],
    since_s: float,
    settled_s: float,
    filt: MotorFilter,
    runs: tuple[MotorFilter, ...],
    current: tuple[float, ...] | None,
    t_s: float,
) -> tuple[float, tuple[float, float]]:
    """Restore ``filt`` and its envelope ``runs`` to the last snapshot at or before
    ``since_s`` (the time the fault was first suspected; for -inf, a slow drift, the oldest
    snapshot taken after ``settled_s``) and re-propagate them without updates through the
    inputs recorded since, and ``current`` (this step's). ``history`` holds (time [s],
    snapshot, inputs) entries. Returns (the time of the state restored [s], 3σ of its winding
    and housing [K]) for the fallback's margin."""
    if not history:
        return t_s, (
            3.0 * math.sqrt(max(filt.p[0][0], 0.0)),
            3.0 * math.sqrt(max(filt.p[1][1], 0.0)),
        )
    index = _restore_index(history, since_s, settled_s)
    snap = history[index][1]
    filt.restore(snap)
    for run in runs:
        run.x = list(snap[0])
    inputs = [history[i][2] for i in range(index + 1, len(history))]
    if current is not None and history[-1][0] < t_s:
        inputs.append(current)
    for step in inputs:
        if step is not None:
            filt.predict(*step)
            for run in runs:
                run.predict_mean(*step)
    base = (3.0 * math.sqrt(max(snap[1][0][0], 0.0)), 3.0 * math.sqrt(max(snap[1][1][1], 0.0)))
    return history[index][0], base


def _restore_index(history: deque[Any], since_s: float, settled_s: float) -> int:
    """The snapshot to restore: the last at or before ``since_s``, else the oldest taken after
    ``settled_s`` (else the first)."""
    index = 0
    for i in range(len(history) - 1, -1, -1):
        if history[i][0] <= since_s:
            return i
        if history[i][0] >= settled_s:
            index = i
    return index
