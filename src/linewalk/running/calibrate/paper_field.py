"""The paper's field test over #114-#119 in numbers: how each published number is read from a
simulation (issue 13, item 4).

The paper (section 6, Fig. 14-16) reports four numbers from its field run; none is a log (no
currents, no ambient series), so what is fitted to them is *fitted to the paper*, not measured.
Each number is read from a run as :func:`field_readings` defines; the wording it rests on is in
:data:`PUBLISHED`. Which quantity (docs/calibration.md, "The paper's field numbers"): the
temperature the robot's system computes and sends to the ground, the paper's steady-state
mapping of the flange reading (``estimated_winding_temperature_*_c`` of the paper-mapping
estimator, the one the paper's strategy acts on), read on a trailing 30 s running mean (the sensor's
noise and 1/16 K steps averaged out, as one reads a plotted curve); the stop is the flange
reading itself (the encoder sits on the motor end, at the housing's temperature). The fit is
in :mod:`linewalk.running.calibrate.paper_field_fit`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from linewalk.core.mission import Mission
from linewalk.core.vocabulary import EventKind
from linewalk.running.sim.result import SimulationResult
from linewalk.running.sim.simulator import simulate

#: the running mean the plotted curves are read on [s]
READING_WINDOW_S = 30.0


@dataclass(frozen=True)
class PublishedNumber:
    """One number of the paper's field test, the run it comes from and the paper's words."""

    key: str
    strategy: str  # the run it is read from: "servo" or "paper"
    value_c: float  # [°C] (a difference in °C is one in K)
    reading: str  # how it is read from a run (field_readings)
    wording: str  # the paper's text it rests on (section 6)


PUBLISHED: tuple[PublishedNumber, ...] = (
    PublishedNumber(
        "servo_stop_flange_c",
        "servo",
        80.0,
        "servo run: the hotter flange reading when the first thermal stop fires (the run's "
        "largest flange reading if it never stops)",
        "when the temperature of the walking wheel reaches 80 °C (the highest temperature of "
        "the encoder working normally is 85 °C), the robot stops performing the inspection task",
    ),
    PublishedNumber(
        "servo_max_difference_115_116_k",
        "servo",
        1.2,
        "servo run: the largest |T_w1 - T_w2| of the estimate on the downhill section of "
        "#115-#116 (brake-side of the span: from #115 to its lowest point)",
        "Taking the robot's patrol task between towers #115 and #116 as an example ... the "
        "temperature rise of the rear wheel walking motor is slightly faster than that of the "
        "front wheel in the downhill section, and the maximum temperature difference between "
        "the front and rear wheel walking motors is 1.2 °C",
    ),
    PublishedNumber(
        "paper_difference_at_117_k",
        "paper",
        8.8,
        "paper's strategy: |T_w1 - T_w2| of the estimate on arrival at tower #117 (the last "
        "sample of span #116-#117)",
        "the temperature difference between the front and rear wheels of walking motors is "
        "8.8 °C after the robot inspects the #116-#117 gears",
    ),
    PublishedNumber(
        "paper_difference_after_117_118_descent_k",
        "paper",
        6.0,
        "paper's strategy: |T_w1 - T_w2| of the estimate where the descent of #117-#118 "
        "ends: at its lowest point",
        "the robot performs unpowered downhill strategy optimization ... in the downhill "
        "section between #117 and #118 gears. After the robot completes unpowered downhill "
        "execution, the temperature difference ... drops to 6 °C",
    ),
)


class ReadingError(ValueError):
    """A run that does not hold what a reading needs (a span never reached, no descent)."""


def _running_mean(values: np.ndarray, time_s: np.ndarray, window_s: float) -> np.ndarray:
    """Trailing running mean over ``window_s`` of a uniformly sampled signal (a reading at a
    moment uses only what came before it)."""
    if len(time_s) < 2:
        return values.copy()
    step = float(np.median(np.diff(time_s)))
    n = max(round(window_s / step), 1)
    if n <= 1:
        return values.copy()
    kernel = np.ones(n) / n
    padded = np.pad(values, (n - 1, 0), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def span_rows(result: SimulationResult, span_index: int, name: str) -> np.ndarray:
    rows = np.flatnonzero(np.asarray(result.signals["span_index"]) == span_index)
    if rows.size == 0:
        raise ReadingError(f"{name}: the run never reached span index {span_index}")
    return rows


def estimated_difference_k(result: SimulationResult) -> np.ndarray:
    """The estimate's front − rear difference on the reading's running mean [K]."""
    s = result.signals
    raw = np.asarray(s["estimated_winding_temperature_front_c"]) - np.asarray(
        s["estimated_winding_temperature_rear_c"]
    )
    return _running_mean(raw, np.asarray(s["time_s"]), READING_WINDOW_S)


def servo_stop_flange_c(servo: SimulationResult) -> float:
    """The hotter flange reading when the first thermal stop fires, else the run's largest [°C]."""
    s = servo.signals
    time_s = np.asarray(s["time_s"])
    hotter = np.fmax(
        np.asarray(s["measured_flange_temperature_front_c"]),
        np.asarray(s["measured_flange_temperature_rear_c"]),
    )
    stops = servo.events_of(EventKind.THERMAL_STOP)
    if stops:
        hotter = hotter[time_s <= stops[0].time_s]
    return float(np.nanmax(hotter))


def servo_max_difference_k(servo: SimulationResult, span_index: int = 1) -> float:
    """Largest |ΔT| of the estimate on a span's downhill section (tower to lowest point) [K]."""
    rows = span_rows(servo, span_index, "servo_max_difference")
    elevation = np.asarray(servo.signals["elevation_m"])[rows]
    downhill = rows[: int(np.argmin(elevation)) + 1]
    return float(np.max(np.abs(estimated_difference_k(servo)[downhill])))


def difference_at_span_end_k(paper: SimulationResult, span_index: int = 2) -> float:
    """|ΔT| of the estimate on arrival at the span's far tower [K]."""
    rows = span_rows(paper, span_index, "difference_at_span_end")
    return float(abs(estimated_difference_k(paper)[rows[-1]]))


def difference_after_descent_k(paper: SimulationResult, span_index: int = 3) -> float:
    """|ΔT| of the estimate where the span's descent ends: its lowest point [K]."""
    rows = span_rows(paper, span_index, "difference_after_descent")
    lowest = rows[int(np.argmin(np.asarray(paper.signals["elevation_m"])[rows]))]
    return float(abs(estimated_difference_k(paper)[lowest]))


def field_readings(servo: SimulationResult, paper: SimulationResult) -> dict[str, float]:
    """The model's value of each :data:`PUBLISHED` number (same keys) [°C or K]."""
    return {
        "servo_stop_flange_c": servo_stop_flange_c(servo),
        "servo_max_difference_115_116_k": servo_max_difference_k(servo),
        "paper_difference_at_117_k": difference_at_span_end_k(paper),
        "paper_difference_after_117_118_descent_k": difference_after_descent_k(paper),
    }


def run_pair(mission: Mission, step_s: float | None = None) -> dict[str, SimulationResult]:
    """The two runs the numbers come from: servo drive and the paper's strategy."""
    return {strategy: simulate(mission, strategy, step_s=step_s) for strategy in ("servo", "paper")}


def deviations_c(readings: dict[str, float]) -> dict[str, float]:
    """Model minus paper for each published number [K]."""
    return {n.key: readings[n.key] - n.value_c for n in PUBLISHED}
