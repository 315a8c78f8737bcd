"""Online adaptation of the housing-to-ambient resistance: an augmented Kalman filter per motor.

The effective R_th2,mod changes with the wind, the sun and the mounting (the paper's eq. 8),
slowly compared with the thermal modes. Each motor gets a filter on the state
x = (T_w, T_s, T_f, θ) with R_th2,mod = R_model·e^θ: the two nodes and the flange sensor's lag
as in :mod:`linewalk.control.estimation.observer`, and θ a random walk of
:attr:`AdaptationTuning.drift_per_sqrt_h` per √hour. The step is the network's exact one
(:func:`linewalk.core.models.thermal.transition` of :func:`~linewalk.core.models.thermal.system_matrices`
at the current R_th2,mod) and its sensitivity to θ a finite difference of it: an extended Kalman
filter in θ, exact in the temperatures. Measurements: the flange samples (y = T_f) and the
winding thermometer's readings (y = T_w).

A value outside :attr:`AdaptationTuning.plausible_range` × R_model, once θ is known to
:attr:`AdaptationTuning.settled_std` or better, is flagged (an event); the flag clears when the
value is back inside by :attr:`AdaptationTuning.clear_margin`. The filter runs beside the
observer's; once settled, the observer steps its own filter with the adapted value
(:meth:`WindingObserver._retune_housing`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.interface import ControlEvent, Measurement
from linewalk.core.models.thermal import ThermalNetwork, transition_step
from linewalk.core.vocabulary import EventKind

THETA_STEP = 1e-4  # finite-difference step of θ
#: a reading this many innovation σ off is not used. The filter has its own gate, not the
#: observer's fault monitor: a housing resistance off the model's is what that monitor reads as
#: a drifting sensor, and it is what this filter is for.
GATE_SIGMAS = 6.0


@dataclass(frozen=True)
class AdaptationTuning:
    """Noise levels and the plausible band of the adapted R_th2,mod."""

    drift_per_sqrt_h: float = 0.3  # σ of θ's random walk per √h [-]
    initial_std: float = 0.3  # σ of θ at the start [-]
    winding_rate_std_k_per_s: float = 5e-3  # unmodelled rate of each node [K/s]
    housing_rate_std_k_per_s: float = 5e-4
    plausible_range: tuple[float, float] = (0.5, 2.0)  # × the model's R_th2,mod
    settled_std: float = 0.1  # θ's σ below which a value outside the band is flagged
    #: a flag clears only once the value is this far back inside the band (relative): a value
    #: hovering at the band's edge raises one event, not one per crossing
    clear_margin: float = 0.05


class HousingResistanceTracker:
    """One motor's augmented filter (see the module docstring)."""

    def __init__(
        self,
        unit: MotorUnit,
        initial_c: tuple[float, float, float],
        sensor_time_constant_s: float,
        tuning: AdaptationTuning | None = None,
    ) -> None:
        self.tuning = tuning or AdaptationTuning()
        self.network = unit.thermal
        self.model_resistance_k_per_w = unit.thermal.housing_ambient_resistance_k_per_w
        self._tau_f = sensor_time_constant_s
        self.x = np.array([*initial_c, 0.0])
        t = self.tuning
        self.p = np.diag([4.0, 4.0, 4.0, t.initial_std**2])
        self.out_of_range = False

    @property
    def resistance_k_per_w(self) -> float:
        """The adapted R_th2,mod [K/W]."""
        return self.model_resistance_k_per_w * math.exp(float(self.x[3]))

    @property
    def relative_std(self) -> float:
        """σ of ln R_th2,mod [-]."""
        return math.sqrt(max(float(self.p[3, 3]), 0.0))

    def _network(self, theta: float, air_factor: float = 1.0) -> ThermalNetwork:
        """The network at θ, R_th2 × the weather's factor over still air (the adaptation
        tracks the still-air value the weather's factor multiplies)."""
        return dataclasses.replace(
            self.network,
            housing_ambient_resistance_k_per_w=self.resistance_at(theta) * air_factor,
        )

    def resistance_at(self, theta: float) -> float:
        return self.model_resistance_k_per_w * math.exp(theta)

    def _nodes(
        self, theta: float, h: float, i2: float, loss_w: float, ambient_c: float, air: float
    ) -> tuple[float, float, float, float, float, float]:
        """(T_w⁺, T_s⁺) from the current state and the transition's f11..f22 at θ."""
        net = self._network(theta, air)
        return transition_step(net, float(self.x[0]), float(self.x[1]), i2, loss_w, ambient_c, h)

    def predict(
        self,
        h: float,
        current_rms_a: float,
        loss_w: float,
        ambient_c: float,
        housing_air_factor: float = 1.0,
    ) -> None:
        """Advance over a step of ``h`` [s] with the observer's inputs (``housing_air_factor``:
        the weather's factor on R_th2 over still air, 1 without weather)."""
        theta = float(self.x[3])
        i2 = current_rms_a * current_rms_a
        air = housing_air_factor
        tw, ts, f11, f12, f21, f22 = self._nodes(theta, h, i2, loss_w, ambient_c, air)
        tw_d, ts_d, *_ = self._nodes(theta + THETA_STEP, h, i2, loss_w, ambient_c, air)
        dw, ds = (tw_d - tw) / THETA_STEP, (ts_d - ts) / THETA_STEP
        e = math.exp(-h / self._tau_f) if self._tau_f > 0.0 else 0.0
        tf = ts + (float(self.x[2]) - ts) * e
        a = np.array(
            [
                [f11, f12, 0.0, dw],
                [f21, f22, 0.0, ds],
                [(1.0 - e) * f21, (1.0 - e) * f22, e, (1.0 - e) * ds],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
        t = self.tuning
        q = np.diag(
            [
                (t.winding_rate_std_k_per_s * h) ** 2,
                (t.housing_rate_std_k_per_s * h) ** 2,
                0.0,
                t.drift_per_sqrt_h**2 * h / 3600.0,
            ]
        )
        self.x = np.array([tw, ts, tf, theta])
        self.p = a @ self.p @ a.T + q

    def update(self, index: int, value_c: float, noise_var_k2: float) -> bool:
        """Kalman update with a reading of state ``index`` (2: the flange, 0: the winding);
        a reading more than :data:`GATE_SIGMAS` innovation σ off is not used (False)."""
        s = float(self.p[index, index]) + noise_var_k2
        nu = value_c - float(self.x[index])
        if abs(nu) > GATE_SIGMAS * math.sqrt(s):
            return False
        gain = self.p[:, index] / s
        self.x = self.x + gain * nu
        self.p = self.p - np.outer(gain, self.p[index, :])
        self.p = 0.5 * (self.p + self.p.T)
        return True

    def check_range(self) -> str | None:
        """A message when the adapted value has just left the plausible band (None otherwise)."""
        low, high = self.tuning.plausible_range
        ratio = math.exp(float(self.x[3]))
        outside = not (low <= ratio <= high) and self.relative_std <= self.tuning.settled_std
        entered = outside and not self.out_of_range
        margin = 1.0 + self.tuning.clear_margin
        if low * margin <= ratio <= high / margin:
            self.out_of_range = False
        elif outside:
            self.out_of_range = True
        if not entered:
            return None
        return (
            f"adapted R_th2,mod {self.resistance_k_per_w:.2f} K/W is {ratio:.2f} × the model's "
            f"{self.model_resistance_k_per_w:.2f} K/W (plausible {low:g}-{high:g} ×, "
            f"σ {100 * self.relative_std:.0f} %)"
        )


class HousingAdaptation:
    """Both motors' trackers beside a :class:`~linewalk.control.estimation.observer.WindingObserver`: fed
    with its inputs, the new flange samples and winding readings; range exits as events."""

    def __init__(self, drivetrain: Drivetrain, tuning: AdaptationTuning | None = None) -> None:
        self.dt = drivetrain
        self.tuning = tuning or AdaptationTuning()
        self.trackers: dict[str, HousingResistanceTracker] = {}
        self._sample_time_s = {"front": -math.inf, "rear": -math.inf}
        self._reading_time_s = -math.inf
        self._events: list[ControlEvent] = []

    def start(self, initial_c: dict[str, tuple[float, float, float]]) -> None:
        lag = self.dt.robot.flange_sensor.time_constant_s
        units = {"front": self.dt.front, "rear": self.dt.rear}
        self.trackers = {
            motor: HousingResistanceTracker(units[motor], x, lag, self.tuning)
            for motor, x in initial_c.items()
        }

    def predict(self, inputs: dict[str, tuple[float, float, float, float, float]]) -> None:
        """One step with the observer's (h [s], I_rms [A], no-load loss [W], (sol-air)
        ambient [°C], the weather's factor on R_th2)."""
        for motor, tracker in self.trackers.items():
            tracker.predict(*inputs[motor])

    def observe(self, m: Measurement, flange_var_k2: float, winding_var_k2: float) -> None:
        """Fold in the measurement's new flange samples and winding readings."""
        flange = {
            "front": (m.flange_temperature_front_c, m.flange_sample_time_front_s),
            "rear": (m.flange_temperature_rear_c, m.flange_sample_time_rear_s),
        }
        for motor, (value, stamp) in flange.items():
            if stamp > self._sample_time_s[motor] and math.isfinite(value):
                self.trackers[motor].update(2, value, flange_var_k2)
            self._sample_time_s[motor] = max(self._sample_time_s[motor], stamp)
        if m.winding_reading_time_s > self._reading_time_s:
            self._reading_time_s = m.winding_reading_time_s
            readings = {"front": m.winding_reading_front_c, "rear": m.winding_reading_rear_c}
            for motor, value in readings.items():
                if math.isfinite(value):
                    self.trackers[motor].update(0, value, winding_var_k2)
        for motor, tracker in self.trackers.items():
            message = tracker.check_range()
            if message is not None:
                self._events.append(
                    ControlEvent(
                        EventKind.HOUSING_RESISTANCE_OUT_OF_RANGE,
                        m.time_s,
                        m.position_m,
                        f"{motor}: {message}",
                        {"motor": motor, "resistance_k_per_w": tracker.resistance_k_per_w},
                    )
                )

    def resistances_k_per_w(self) -> tuple[float, float]:
        """The adapted (front, rear) R_th2,mod [K/W] (NaN before the start)."""
        if not self.trackers:
            return math.nan, math.nan
        return (
            self.trackers["front"].resistance_k_per_w,
            self.trackers["rear"].resistance_k_per_w,
        )

    def pop_events(self) -> list[ControlEvent]:
        out = list(self._events)
        self._events.clear()
        return out
