"""A log cut into the stretches the replay can integrate: a step longer than :data:`GAP_STEPS`
typical steps (a telemetry dropout), a new ``boot_id`` (a reboot), or a step whose current,
speed or ambient is missing ends a segment; each segment then starts from its own estimated
state (:mod:`linewalk.running.calibrate.fit`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from linewalk.running.calibrate.signals import Segment

#: a step longer than this many typical (median) steps is a gap: the log is cut there
GAP_STEPS = 5.0
#: a segment shorter than this is dropped (its start state would cost more than it tells)
MIN_SEGMENT_S = 120.0


@dataclass(frozen=True)
class Split:
    """A log cut into segments, with what was cut and why (for the report)."""

    segments: list[Segment]
    gaps: int  # steps longer than GAP_STEPS typical steps
    reboots: int  # changes of boot_id
    missing_steps: int  # steps without a current, speed or ambient
    dropped_s: float  # log time in segments shorter than MIN_SEGMENT_S
    bridged: int = 0  # input cells interpolated over short missing runs


def _usable_steps(whole: Segment) -> tuple[np.ndarray, int, int, int]:
    """Per row k whether the step ending there can be replayed, and the counts of gaps,
    reboots and steps with missing inputs."""
    n = whole.rows
    steps = np.diff(whole.time_s)
    ok = np.ones(n, dtype=bool)
    gap = np.zeros(n, dtype=bool)
    if steps.size:
        gap[1:] = steps > GAP_STEPS * float(np.median(steps))
    reboot = np.zeros(n, dtype=bool)
    if whole.boot is not None and n > 1:
        reboot[1:] = whole.boot[1:] != whole.boot[:-1]
    missing = ~np.isfinite(whole.ambient_c)
    for sig in whole.motors.values():
        missing |= ~sig.usable_steps()
    missing[0] = False
    ok &= ~(gap | reboot | missing)
    return ok, int(gap.sum()), int(reboot.sum()), int((missing & ~gap & ~reboot).sum())


def split(whole: Segment) -> Split:
    """Cut ``whole`` (one table, :func:`segment`) into the segments the replay can integrate:
    at each step that is a gap, a reboot, or lacks an input (see the module docstring). A
    segment spans rows lo … hi where every step lo+1 … hi is usable; its start state is row lo's."""
    ok, gaps, reboots, missing = _usable_steps(whole)
    bounds, lo = [], 0
    for k in range(1, whole.rows + 1):
        if k == whole.rows or not ok[k]:
            bounds.append((lo, k))  # rows lo … k−1
            lo = k
    out, dropped = [], 0.0
    for lo, hi in bounds:
        duration = float(whole.time_s[hi - 1] - whole.time_s[lo])
        if hi - lo < 2 or duration < MIN_SEGMENT_S:
            dropped += duration
            continue
        out.append(
            Segment(
                whole.source,
                whole.time_s[lo:hi],
                whole.ambient_c[lo:hi],
                {m: sig.rows(lo, hi) for m, sig in whole.motors.items()},
                table_start=lo == 0,
                first_row=lo,
            )
        )
    return Split(out, gaps, reboots, missing, dropped, whole.bridged)
