"""An event's ``detail`` text, written once for every engine.

The reference simulator (:mod:`linewalk.running.sim.watch`, :mod:`linewalk.running.sim.simulator`) and the
supervisor (:mod:`linewalk.control.safety.supervisor`) format their events' details with these
functions; the batch engine (:mod:`linewalk.running.batch.engine`) rebuilds its events' details with
the same functions from the values its kernel keeps in an event's row. One function per
kind of detail, so that a changed wording changes both engines.
"""

from __future__ import annotations

import math

#: why a thermal stop ended by the hysteresis (every estimate back below its resume level)
COOLED = "cooled"
#: why a thermal stop began (the detail of its event): a flange estimate at its stop level,
#: or a winding estimate at its stop level (or not finite)
FLANGE_LIMIT = "flange_limit"
WINDING_LIMIT = "winding_limit"


def thermal_resume(stopped_s: float, why: str) -> str:
    """A thermal stop's end: how long it lasted [s] and why it ended."""
    return f"stopped {stopped_s:.0f} s ({why})"


def braking_shortfall(slope_angle_rad: float, speed_m_per_s: float) -> str:
    return f"slope {math.degrees(slope_angle_rad):.1f}°, speed {speed_m_per_s:.2f} m/s"


def overspeed(speed_m_per_s: float) -> str:
    return f"{speed_m_per_s:.2f} m/s"


def winding_limit(motor: str, winding_c: float) -> str:
    return f"{motor} {winding_c:.1f} °C"


def encoder_limit(motor: str, flange_c: float) -> str:
    return f"{motor} flange {flange_c:.1f} °C"


def thermal_runaway(motor: str, sustained_a: float, runaway_a: float) -> str:
    return f"{motor} {sustained_a:.2f} A RMS sustained > runaway current {runaway_a:.2f} A"


def battery_empty(state_of_charge: float) -> str:
    return f"SOC {state_of_charge:.3f}"


def stalled(still_s: float) -> str:
    return f"no motion for {still_s:.0f} s"


def timeout(max_time_s: float) -> str:
    return f"max_time_s = {max_time_s} s reached"


def stretch(start_m: float, end_m: float, reason: str) -> str:
    """A stretch of the supervisor's envelope (an escalation planned for it, a halt before it)."""
    return f"{start_m:.0f}-{end_m:.0f} m: {reason}"


def unplanned_braking(speed_m_per_s: float, reference_m_per_s: float) -> str:
    return (
        f"unplanned: {max(speed_m_per_s, 0.0):.2f} m/s against the reference "
        f"{reference_m_per_s:.2f} m/s; unpowered braking does not hold it"
    )
