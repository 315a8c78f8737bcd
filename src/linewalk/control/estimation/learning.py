"""Learn each motor online (issue 22 items 2 and 5): a joint state-and-parameter filter per
motor on x = (T_w, T_s, T_f, θ1, θ2, θ3) with R_th1 = R_th1,file·e^θ1, R_th2 = R_th2,file·e^θ2
and the housing's capacity C_s = C_s,file·e^θ3 (a housing slower or quicker than the file's
otherwise reads as a wrong R_th2 while it heats).

The nodes and the flange sensor's lag are the observer's (:mod:`.observer`), stepped with the
network's exact transition at the current θ; the sensitivities to each θ are finite
differences of that step (an extended Kalman filter in θ, exact in the temperatures). Each θ
is a random walk of :attr:`~linewalk.core.params.estimation.LearningTuning.drift_per_sqrt_h`
per √hour. Measurements: the flange samples (y = T_f; with the measured currents as the heat
input they pin R_th2) and the winding thermometer's readings at holds (y = T_w; they pin
R_th1, which the flange sees only through the transients).

The prior is the robot file (the datasheet, or a ``linewalk calibrate`` result) with its
tolerance (:class:`~linewalk.core.params.records.MotorToleranceParams`, ``[motor_tolerance]``):
θ starts at 0 with σ = half the band (the band is the prior's 2σ; defaults ±20 % housing path,
R_th2 and C_s, ±10 % winding path, R_th1). Bad values (item 5): a learned value is clamped to the band and to time
constants R·C of 1 s–10 h, never NaN; reaching the band's edge raises ``model_mismatch``
naming the motor and the parameter (the motor is outside the file's tolerance). A filter whose
state or covariance is no longer finite, or whose flange innovations are inconsistent with it
(the mean normalised innovation squared over a window above its bound, the innovations'
variance floored at a tolerated misfit: a motor just outside its band, clamped, misfits by a
few tenths of a kelvin and goes on), has diverged: it stops,
the observer goes back to the fixed model (the file's values), and ``model_mismatch`` says so.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque

import numpy as np

from linewalk.core.drivetrain import Drivetrain, MotorUnit
from linewalk.core.interface import ControlEvent, Measurement
from linewalk.core.models.thermal import ThermalNetwork, transition_step
from linewalk.core.params.estimation import LearningTuning
from linewalk.core.vocabulary import EventKind

MOTORS = ("front", "rear")
#: the learned parameters, in the state's order after the three temperatures
PARAMETERS = ("R_th1", "R_th2", "C_s")
N_THETA = len(PARAMETERS)
THETA_STEP = 1e-4  # finite-difference step of θ


def theta_bounds(
    resistance_k_per_w: float, capacity_j_per_k: float, tolerance: float, tuning: LearningTuning
) -> tuple[float, float]:
    """The range of θ = ln(R/R_file): the band ±``tolerance`` and the time constant R·C within
    the tuning's 1 s–10 h."""
    tau = resistance_k_per_w * capacity_j_per_k
    low = max(math.log(1.0 - tolerance), math.log(tuning.min_time_constant_s / tau))
    high = min(math.log(1.0 + tolerance), math.log(tuning.max_time_constant_s / tau))
    return low, max(low, high)


@dataclasses.dataclass
class Learned:
    """One learned parameter: value and σ, the file's value (K/W for a resistance, J/K for a
    capacity)."""

    value: float
    std: float
    file_value: float


class MotorLearner:
    """One motor's joint filter (see the module docstring); ``tolerance``: the (winding path,
    housing path) band."""

    def __init__(
        self,
        unit: MotorUnit,
        initial_c: tuple[float, float, float],
        sensor_time_constant_s: float,
        tolerance: tuple[float, float],
        tuning: LearningTuning | None = None,
    ) -> None:
        self.tuning = t = tuning or LearningTuning()
        self.network = net = unit.thermal
        self.file_values = (
            net.winding_housing_resistance_k_per_w,
            net.housing_ambient_resistance_k_per_w,
            net.housing_capacity_j_per_k,
        )
        self._tau_f = sensor_time_constant_s
        r1, r2, cs = self.file_values
        band = (tolerance[0], tolerance[1], tolerance[1])
        self.bounds = (
            theta_bounds(r1, net.winding_capacity_j_per_k, band[0], t),
            theta_bounds(r2, cs, band[1], t),
            theta_bounds(cs, r2, band[2], t),
        )
        self.band = band
        self.prior_std = tuple(0.5 * b for b in band)
        self.x = np.array([*initial_c, 0.0, 0.0, 0.0])
        p = np.zeros((3 + N_THETA, 3 + N_THETA))
        p[:3, :3] = t.initial_common_std_k**2
        p[0, 0] += 4.0
        p[1, 1] += 4.0
        p[2, 2] += 0.09
        for k, std in enumerate(self.prior_std):
            p[3 + k, 3 + k] = std * std
        self.p = p
        self.diverged = ""  # why the filter stopped ("" while it runs)
        self.at_edge = [False] * N_THETA  # each parameter clamped to its band now
        self._nis: deque[float] = deque(maxlen=t.divergence_window)

    # ------------------------------------------------------------------ values
    def value(self, k: int) -> float:
        """Learned parameter ``k`` of :data:`PARAMETERS` (K/W or J/K); the file's once diverged."""
        if self.diverged:
            return self.file_values[k]
        return self.file_values[k] * math.exp(float(self.x[3 + k]))

    def resistance_k_per_w(self, k: int) -> float:
        """Learned R_th1 (k = 0) or R_th2 (k = 1) [K/W]; the file's once diverged."""
        return self.value(k)

    def relative_std(self, k: int) -> float:
        """σ of ln(parameter ``k``) (≈ the relative σ); the prior's once diverged."""
        if self.diverged:
            return self.prior_std[k]
        return math.sqrt(max(float(self.p[3 + k, 3 + k]), 0.0))

    def learned(self, k: int) -> Learned:
        value = self.value(k)
        return Learned(value, value * self.relative_std(k), self.file_values[k])

    @property
    def winding_std_k(self) -> float:
        """σ of the filter's winding temperature [K] (NaN once diverged)."""
        return math.nan if self.diverged else math.sqrt(max(float(self.p[0, 0]), 0.0))

    # ------------------------------------------------------------------ step
    def _network(self, theta: list[float], air: float) -> ThermalNetwork:
        r1, r2, cs = self.file_values
        return dataclasses.replace(
            self.network,
            winding_housing_resistance_k_per_w=r1 * math.exp(theta[0]),
            housing_ambient_resistance_k_per_w=r2 * math.exp(theta[1]) * air,
            housing_capacity_j_per_k=cs * math.exp(theta[2]),
        )

    def _nodes(
        self, theta: list[float], h: float, inputs: tuple[float, float, float, float]
    ) -> tuple[float, float, float, float, float, float]:
        """(T_w⁺, T_s⁺, f11, f12, f21, f22) of the step at θ (inputs: I², loss, ambient, air)."""
        i2, loss_w, ambient_c, air = inputs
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
        """Advance over ``h`` [s] with the observer's inputs (``housing_air_factor``: the
        weather's factor on R_th2 over still air; the filter learns the still-air value)."""
        if self.diverged:
            return
        th = [float(v) for v in self.x[3:]]
        inputs = (current_rms_a * current_rms_a, loss_w, ambient_c, housing_air_factor)
        tw, ts, f11, f12, f21, f22 = self._nodes(th, h, inputs)
        e = math.exp(-h / self._tau_f) if self._tau_f > 0.0 else 0.0
        g = 1.0 - e
        a = np.eye(3 + N_THETA)
        a[0, :3] = (f11, f12, 0.0)
        a[1, :3] = (f21, f22, 0.0)
        a[2, :3] = (g * f21, g * f22, e)
        for k in range(N_THETA):
            moved = list(th)
            moved[k] += THETA_STEP
            wk, sk, *_ = self._nodes(moved, h, inputs)
            dw, ds = (wk - tw) / THETA_STEP, (sk - ts) / THETA_STEP
            a[0, 3 + k], a[1, 3 + k], a[2, 3 + k] = dw, ds, g * ds
        t = self.tuning
        qs = (t.housing_rate_std_k_per_s * h) ** 2
        q = np.zeros_like(a)
        q[0, 0] = (t.winding_rate_std_k_per_s * h) ** 2
        q[1, 1], q[1, 2], q[2, 1], q[2, 2] = qs, g * qs, g * qs, g * g * qs
        for k in range(N_THETA):
            q[3 + k, 3 + k] = t.drift_per_sqrt_h**2 * h / 3600.0
        self.x = np.array([tw, ts, ts + (float(self.x[2]) - ts) * e, *th])
        self.p = a @ self.p @ a.T + q
        self._check_finite()

    def update(self, index: int, value_c: float, noise_var_k2: float) -> bool:
        """Kalman update with a reading of state ``index`` (2: the flange, 0: the winding);
        False when not used (gated off, or the filter has stopped). θ is clamped to its band
        after the update."""
        if self.diverged or not math.isfinite(value_c):
            return False
        s = float(self.p[index, index]) + noise_var_k2
        nu = value_c - float(self.x[index])
        if index == 2:
            self._nis.append(nu * nu / (s + self.tuning.divergence_floor_k**2))
        if abs(nu) > self.tuning.gate_sigmas * math.sqrt(s):
            self._check_consistency()
            return False
        gain = self.p[:, index] / s
        self.x = self.x + gain * nu
        self.p = self.p - np.outer(gain, self.p[index, :])
        self.p = 0.5 * (self.p + self.p.T)
        self._clamp()
        self._check_finite()
        self._check_consistency()
        return True

    # ------------------------------------------------------------------ bad values
    def _clamp(self) -> None:
        for k, (low, high) in enumerate(self.bounds):
            theta = float(self.x[3 + k])
            self.at_edge[k] = not (low < theta < high)
            self.x[3 + k] = min(max(theta, low), high)

    def _check_finite(self) -> None:
        if not self.diverged and not (np.isfinite(self.x).all() and np.isfinite(self.p).all()):
            self.diverged = "its state or covariance is no longer finite"

    def _check_consistency(self) -> None:
        nis = self._nis
        if self.diverged or len(nis) < (nis.maxlen or 0):
            return
        mean = sum(nis) / len(nis)
        if mean > self.tuning.divergence_nis:
            self.diverged = (
                f"its flange innovations are inconsistent with it (mean normalised innovation "
                f"squared {mean:.1f} over the last {len(nis)} samples, bound "
                f"{self.tuning.divergence_nis:g})"
            )


class MotorLearning:
    """Both motors' learners beside a :class:`~.observer.WindingObserver`: fed with its inputs,
    the new flange samples and winding readings; band exits and divergence as
    ``model_mismatch`` events (once per motor and parameter, and once per divergence)."""

    def __init__(self, drivetrain: Drivetrain, tuning: LearningTuning | None = None) -> None:
        self.dt = drivetrain
        self.tuning = tuning or LearningTuning()
        tol = drivetrain.robot.motor_tolerance
        self.tolerance = (tol.winding_path, tol.housing_path)
        self.learners: dict[str, MotorLearner] = {}
        self._sample_time_s = dict.fromkeys(MOTORS, -math.inf)
        self._reading_time_s = -math.inf
        self._raised: set[tuple[str, str]] = set()
        self._events: list[ControlEvent] = []

    def start(self, initial_c: dict[str, tuple[float, float, float]]) -> None:
        lag = self.dt.robot.flange_sensor.time_constant_s
        units = {"front": self.dt.front, "rear": self.dt.rear}
        self.learners = {
            motor: MotorLearner(units[motor], x, lag, self.tolerance, self.tuning)
            for motor, x in initial_c.items()
        }

    def predict(self, inputs: dict[str, tuple[float, float, float, float, float]]) -> None:
        """One step with the observer's (h [s], I_rms [A], no-load loss [W], (sol-air)
        ambient [°C], the weather's factor on R_th2)."""
        for motor, learner in self.learners.items():
            learner.predict(*inputs[motor])

    def observe(
        self, m: Measurement, flange_var_k2: float, winding_var_k2: float, faulted: set[str]
    ) -> None:
        """Fold in the measurement's new flange samples and winding readings (none of a
        motor in ``faulted``: its flange sensor is no longer trusted)."""
        flange = {
            "front": (m.flange_temperature_front_c, m.flange_sample_time_front_s),
            "rear": (m.flange_temperature_rear_c, m.flange_sample_time_rear_s),
        }
        for motor, (value, stamp) in flange.items():
            if stamp > self._sample_time_s[motor] and motor not in faulted:
                self.learners[motor].update(2, value, flange_var_k2)
            self._sample_time_s[motor] = max(self._sample_time_s[motor], stamp)
        if m.winding_reading_time_s > self._reading_time_s:
            self._reading_time_s = m.winding_reading_time_s
            readings = {"front": m.winding_reading_front_c, "rear": m.winding_reading_rear_c}
            for motor, value in readings.items():
                if motor not in faulted:
                    self.learners[motor].update(0, value, winding_var_k2)
        for motor, learner in self.learners.items():
            self._note(motor, learner, m)

    def _note(self, motor: str, learner: MotorLearner, m: Measurement) -> None:
        """Book the events of ``learner``'s state now (each at most once)."""
        if learner.diverged and (motor, "diverged") not in self._raised:
            self._raised.add((motor, "diverged"))
            self._event(
                m,
                motor,
                ", ".join(PARAMETERS),
                f"the learning stopped: {learner.diverged}; "
                "the estimate goes on with the robot file's values",
            )
        for k, name in enumerate(PARAMETERS):
            if learner.diverged or not learner.at_edge[k] or (motor, name) in self._raised:
                continue
            self._raised.add((motor, name))
            v = learner.learned(k)
            unit = "J/K" if name.startswith("C") else "K/W"
            self._event(
                m,
                motor,
                name,
                f"learned {name} {v.value:.4g} {unit} is {v.value / v.file_value:.2f} × the "
                f"robot file's {v.file_value:.4g} {unit}, at the edge of its tolerance "
                f"±{learner.band[k]:.0%} (clamped there)",
            )

    def _event(self, m: Measurement, motor: str, parameter: str, detail: str) -> None:
        self._events.append(
            ControlEvent(
                EventKind.MODEL_MISMATCH,
                m.time_s,
                m.position_m,
                f"{motor} motor {parameter}: {detail}",
                {"motor": motor, "parameter": parameter},
            )
        )

    def summary(self) -> dict[str, dict[str, dict[str, float]]]:
        """motor → parameter → its learned value, σ and the robot file's value (SI, units in
        the names): the run summary's ``learned``."""
        out: dict[str, dict[str, dict[str, float]]] = {}
        for motor, learner in self.learners.items():
            out[motor] = {}
            for k, name in enumerate(PARAMETERS):
                v = learner.learned(k)
                unit = "j_per_k" if name.startswith("C") else "k_per_w"
                out[motor][name] = {
                    f"value_{unit}": v.value,
                    f"std_{unit}": v.std,
                    f"file_{unit}": v.file_value,
                }
        return out

    def pop_events(self) -> list[ControlEvent]:
        out = list(self._events)
        self._events.clear()
        return out
