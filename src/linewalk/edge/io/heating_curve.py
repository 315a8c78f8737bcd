"""One constant-current heating curve of a motor (:func:`linewalk.edge.io.export.heating_table`):
exact steps of the two-node network, ending where the winding reaches a limit."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from linewalk.core.models import thermal

if TYPE_CHECKING:
    from linewalk.core.models.thermal import ThermalNetwork
    from linewalk.core.weather.air import MotorAir


def heating_curve(
    net: ThermalNetwork,
    current_a: float,
    start_c: float,
    ambient_c: float,
    times_s: np.ndarray,
    no_load_loss_w: float,
    air: MotorAir | None = None,
    stop_c: float = math.inf,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times [s], winding [°C], housing [°C]) from ``start_c`` at the output ``times_s``, the
    winding and housing both starting at ``start_c``, in still air at ``ambient_c`` (or in
    ``air``'s wind and sun).

    The curve ends at the time the winding reaches ``stop_c`` (found within its step by
    bisection: each step is exact for any length), and wherever the network has no finite
    answer any more (a runaway current's temperature overflows)."""
    tw, ts, tt = [start_c], [start_c], [0.0]

    def advance(k: int, dt: float) -> tuple[float, float] | None:
        """The state ``dt`` after sample ``k``; None where it overflows or is not finite."""
        step_net, air_c = (
            (net, ambient_c) if air is None else air.network(0.0, net, ts[k], 0.0, 0.0)
        )
        try:
            s = thermal.step(step_net, tw[k], ts[k], current_a, air_c, dt, no_load_loss_w)
        except OverflowError:
            return None
        out = (s.winding_temperature_c, s.housing_temperature_c)
        return out if all(map(math.isfinite, out)) else None

    for k in range(len(times_s) - 1):
        dt = float(times_s[k + 1] - times_s[k])
        nxt = advance(k, dt)
        if nxt is not None and nxt[0] < stop_c:
            tw.append(nxt[0])
            ts.append(nxt[1])
            tt.append(float(times_s[k + 1]))
            continue
        if math.isinf(stop_c):
            break  # no finite answer (not met below the runaway current)
        lo, hi = 0.0, dt  # the winding reaches stop_c between lo and hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            got = advance(k, mid)
            lo, hi = (mid, hi) if got is not None and got[0] < stop_c else (lo, mid)
        last = advance(k, hi)
        if last is not None:
            tw.append(last[0])
            ts.append(last[1])
            tt.append(float(times_s[k]) + hi)
        break
    return np.array(tt), np.array(tw), np.array(ts)
