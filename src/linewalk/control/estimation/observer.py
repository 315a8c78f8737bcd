"""Winding-temperature observer: a Kalman filter per motor on the two-node thermal network.

State per motor x = (T_w, T_s, T_f) [°C]: winding, housing and the flange sensor's own lagged
temperature. Over one step the network is linear in (T_w, T_s) for a given RMS current (the
copper resistance R(T_w) is affine in T_w), so the process model is the exact discretisation
that :func:`linewalk.core.models.thermal.step` computes, time-varying with I_rms² and the no-load
loss; the filter is a linear time-varying Kalman filter, not a linearisation. The sensor lag
follows the plant's sensor model: T_f ← T_s⁺ + (T_f − T_s⁺)·e^{−h/τ_f} with the housing at the
step's end. Measurement: y = T_f + noise, R = σ² + q²/12 (noise and quantisation step q).

Inputs per step (the :class:`~linewalk.core.interface.Estimator` protocol): the command that was
applied over the step just ended (mode and rear duty), and the measurement at its end: mean
armature currents, odometry (no-load loss k_f·ω), ambient, and the flange samples (a sample is
new when its sample time changed). The rear RMS current follows from the measured mean and the
commanded duty through the chopper waveform at the estimated winding resistance.

Winding-thermometer readings (:mod:`linewalk.core.models.thermometer`, taken while the robot is
clamped) are a second measurement, y = T_w + noise, folded in when new: they pin the winding
node that the flange sees only through R_th1.

Process noise covers relative errors ``parameter_uncertainty`` of every thermal resistance and
capacity and ``heat_uncertainty`` of the heat input: per step, the first-order change of each
node's rate with those errors, treated as noise correlated over ``correlation_time_s``.

Three model-only runs of each motor, with every thermal resistance and capacity scaled by
(1 − δ), 1 and 1/(1 − δ) (δ = ``parameter_uncertainty``) and anchored to the filter
``band_settle_s`` after the start, give the fault monitor the envelope that catches drifts too
slow for the innovation CUSUM. The nominal run belongs in it: scaling every resistance and
capacity together does not bracket the nominal response (the time constants scale by the square
of what the rises scale by), and on a generated line at 0 °C the nominal plant's flange left the
two outer runs' range by more than the floor after an hour, a false drift.

Model mismatch (:mod:`linewalk.control.estimation.mismatch`): every flange sample the filter
uses feeds a batch-means t-test on its normalised innovation; a motor whose innovations keep a
bias raises ``model_mismatch`` (once per motor, through :meth:`WindingObserver.pop_events`). It
only warns: the filter goes on as before.

Faults (:mod:`linewalk.control.estimation.faults`): a faulted sensor is no longer used. The filter of that
motor and its envelope runs are rolled back to their state before the fault was suspected
and then run on the model alone. The reported winding (housing) temperature is the highest of
the filter and its runs, plus 3σ of the filter at the rollback point, plus a margin
min(``fallback_margin_rate``·(t − t_good), ``fallback_margin_max``) that grows with the time
since the last good sample, so the estimate never reads cold. The growth is capped: a
model-only estimate of a motor that cools at rest converges to the ambient, and an unbounded
margin would hold the robot in a thermal stop for ever. The reported housing temperature is the
housing node (ahead of the lagged flange reading while heating), which is what the safety
supervisor compares with the flange limit.
"""

from __future__ import annotations

import math
from collections import deque
from typing import TYPE_CHECKING

from linewalk.control.estimation.faults import MOTORS, FlangeFaultMonitor
from linewalk.control.estimation.housing_adaptation import AdaptationTuning, HousingAdaptation
from linewalk.control.estimation.learning import MotorLearning
from linewalk.control.estimation.mismatch import InnovationMismatchTest
from linewalk.control.estimation.motor_filter import MotorFilter, Snapshot, scaled_unit
from linewalk.control.estimation.observer_fallback import rollback
from linewalk.core.drivetrain import Drivetrain
from linewalk.core.interface import Command, ControlEvent, Measurement, Mode, WindingEstimate
from linewalk.core.models.channels import chopper_waveform, rear_rms_from_mean_a
from linewalk.core.models.thermal import transition
from linewalk.core.models.thermometer import reading_std_k
from linewalk.core.params.estimation import (
    FaultSettings,
    LearningTuning,
    MismatchSettings,
    ObserverTuning,
)

if TYPE_CHECKING:
    from linewalk.core.weather.air import MotorAir

#: MotorFilter, ObserverTuning (motor_filter.py) and transition (models.thermal) lived here
__all__ = ["MotorFilter", "ObserverTuning", "WindingObserver", "transition"]

_Inputs = tuple[
    float, float, float, float, float
]  # step [s], RMS current [A], no-load loss [W], (sol-air) ambient [°C], R_th2's wind factor
_HistoryEntry = tuple[float, Snapshot, _Inputs | None]


#: the adapted R_th2,mod replaces the filter's once it differs by more than this
RETUNE_FRACTION = 0.03
#: innovations of a winding-thermometer reading beyond this many σ are not used
WINDING_READING_GATE = 5.0
#: σ of a winding reading when the robot names no thermometer [K]
DEFAULT_WINDING_READING_STD_K = 0.5


def _winding_reading_var_k2(drivetrain: Drivetrain) -> float:
    """Variance of one winding-thermometer reading [K²] (:func:`thermometer.reading_std_k`)."""
    p = drivetrain.robot.winding_thermometer
    if p is None:
        return DEFAULT_WINDING_READING_STD_K**2
    unit = drivetrain.front
    std = reading_std_k(
        p.test_current_a,
        p.voltage_noise_std_v,
        p.voltage_resolution_v,
        unit.resistance_ref_ohm,
        unit.temperature_coefficient_per_k,
    )
    return max(std, 1e-3) ** 2


class WindingObserver:
    """Kalman observer of both motors with flange-sensor fault handling (an ``Estimator``).

    ``initial_c`` gives (winding, housing) start temperatures [°C] per motor; by default the
    filter starts at the first valid flange sample (or the ambient) with a large common-mode
    uncertainty. ``faults`` maps motor → {fault kind: time flagged [s]}.
    """

    def __init__(
        self,
        drivetrain: Drivetrain,
        tuning: ObserverTuning | None = None,
        fault_settings: FaultSettings | None = None,
        initial_c: dict[str, tuple[float, float]] | None = None,
        air: MotorAir | None = None,
        adaptation: AdaptationTuning | None = None,
        mismatch: MismatchSettings | None = None,
        learning: LearningTuning | None = None,
    ) -> None:
        self.dt = drivetrain
        # each motor's R_th1 and R_th2 learned online (None: the fixed model; learning.py)
        self.learning = MotorLearning(drivetrain, learning) if learning else None
        # the test of the flange innovations against the model (model_mismatch events)
        self.mismatch = InnovationMismatchTest(mismatch)
        self.air = air  # the forecast's wind and sun on the housings (None: measured ambient)
        # the housing-to-ambient resistance tracked online (None: not tracked)
        self.adaptation = HousingAdaptation(drivetrain, adaptation) if adaptation else None
        self.tuning = tuning or ObserverTuning()
        sensor = drivetrain.robot.flange_sensor
        self.sensor = sensor
        self.noise_var_k2 = sensor.noise_std_k**2 + sensor.resolution_k**2 / 12.0
        self.winding_reading_var_k2 = _winding_reading_var_k2(drivetrain)
        self._winding_reading_time_s = -math.inf
        self.monitor = FlangeFaultMonitor(sensor, fault_settings)
        self._initial = initial_c
        chop = drivetrain.robot.brake_chopper
        self._period = 1.0 / chop.pwm_frequency_hz
        self._units = {"front": drivetrain.front, "rear": drivetrain.rear}
        self.filters: dict[str, MotorFilter] = {}
        # model only with the thermal parameters at both ends of their uncertainty, anchored to
        # the filter once it has settled: the envelope that catches slow drifts
        self.open_loop: dict[str, tuple[MotorFilter, ...]] = {}
        delta = self.tuning.parameter_uncertainty
        self._envelope_scales = (1.0 - delta, 1.0, 1.0 / (1.0 - delta)) if delta < 1.0 else (1.0,)
        self._t_start = math.nan
        self._anchored = False
        self._t: float | None = None
        self._position = math.nan
        self._speed = 0.0
        self._last_reading = {m: math.nan for m in MOTORS}
        self._fallback_since: dict[str, float] = {}
        self._fallback_base: dict[str, tuple[float, float]] = {}
        self._inputs: dict[str, _Inputs] = {}
        self._history: dict[str, deque[_HistoryEntry]] = {m: deque() for m in MOTORS}
        self.rejected_samples = {m: 0 for m in MOTORS}

    # ------------------------------------------------------------------ public
    @property
    def faults(self) -> dict[str, dict[str, float]]:
        """motor → {fault kind: time flagged [s]}."""
        return self.monitor.faults

    def winding_std_k(self, motor: str) -> float:
        """Standard deviation of the winding estimate [K]."""
        return math.sqrt(max(self.filters[motor].p[0][0], 0.0))

    # ------------------------------------------------------------------ inputs
    def _rms_currents(self, command: Command, m: Measurement) -> tuple[float, float]:
        front = abs(m.armature_current_front_a)
        rear = abs(m.armature_current_rear_a)
        if command.mode is Mode.HOLD and m.clamped:
            return 0.0, 0.0
        if command.mode is Mode.BRAKE and rear > 0.0:
            chop = self.dt.robot.brake_chopper
            duty = min(max(command.rear_duty, 0.0), chop.max_duty)
            winding = self.filters["rear"].x[0]
            loop = self.dt.rear.resistance_ohm(winding) + chop.resistance_ohm
            wave = chopper_waveform(duty, self.dt.rear.inductance_h / loop, self._period)
            rear = rear_rms_from_mean_a(rear, wave)
        return front, rear

    def _start(self, t: float, m: Measurement) -> None:
        ambient = m.ambient_temperature_c
        lag = self.sensor.time_constant_s
        for motor, value in (
            ("front", m.flange_temperature_front_c),
            ("rear", m.flange_temperature_rear_c),
        ):
            if self._initial is not None and motor in self._initial:
                tw, ts = self._initial[motor]
                tf = ts
            else:
                ok = math.isfinite(value) and (
                    self.monitor.settings.plausible_min_c
                    <= value
                    <= self.monitor.settings.plausible_max_c
                )
                tw = ts = tf = value if ok else ambient
            self.filters[motor] = MotorFilter(self._units[motor], lag, self.tuning, tw, ts, tf)
            self.open_loop[motor] = tuple(
                MotorFilter(scaled_unit(self._units[motor], k), lag, self.tuning, tw, ts, tf)
                for k in self._envelope_scales
            )
        self._position = m.position_m
        self._speed = m.speed_m_per_s

    # ------------------------------------------------------------------ step
    def step(self, t_s: float, command: Command, m: Measurement) -> WindingEstimate:
        if self._t is None:
            self._begin(t_s, m)
            h = 0.0
        else:
            h = t_s - self._t
            self._t = t_s
        if h > 0.0:
            self._predict(h, command, m)
        if not self._anchored and t_s - self._t_start >= self.tuning.band_settle_s:
            self._anchored = True
            for motor in MOTORS:
                if not self.monitor.faulted(motor):
                    for run in self.open_loop[motor]:
                        run.x = list(self.filters[motor].x)
        self._correct(t_s, m, h)
        self._fuse_winding_readings(m)
        self._remember(t_s, h)
        wf, sf_ = self._reported("front", t_s)
        wr, sr_ = self._reported("rear", t_s)
        if self.learning is not None:
            return self._learn(h, m, (wf, wr, sf_, sr_))
        if self.adaptation is None:
            return WindingEstimate(wf, wr, sf_, sr_)
        return self._adapt(h, m, (wf, wr, sf_, sr_))

    def _begin(self, t_s: float, m: Measurement) -> None:
        """The first step: the filters, the adaptation's and the learning's."""
        self._start(t_s, m)
        self._t = self._t_start = t_s
        x = {mo: self.filters[mo].x for mo in MOTORS}
        for part in (self.adaptation, self.learning):
            if part is not None:
                part.start({mo: (v[0], v[1], v[2]) for mo, v in x.items()})

    def _adapt(
        self, h: float, m: Measurement, reported: tuple[float, float, float, float]
    ) -> WindingEstimate:
        """Step the R_th2 adaptation alone (``adaptation``, without learning)."""
        assert self.adaptation is not None
        if h > 0.0:
            self.adaptation.predict(self._inputs)
        self.adaptation.observe(m, self.noise_var_k2, self.winding_reading_var_k2)
        self._retune_housing()
        return WindingEstimate(*reported, *self.adaptation.resistances_k_per_w())

    def _learn(
        self, h: float, m: Measurement, reported: tuple[float, float, float, float]
    ) -> WindingEstimate:
        """Step the learning, retune the filters with its values and hand them on."""
        learning = self.learning
        assert learning is not None
        if h > 0.0:
            learning.predict(self._inputs)
        faulted = {motor for motor in MOTORS if self.monitor.faulted(motor)}
        learning.observe(m, self.noise_var_k2, self.winding_reading_var_k2, faulted)
        fraction = learning.tuning.retune_fraction
        learned: dict[str, float] = {}  # WindingEstimate's per-motor fields, by name
        for motor, learner in learning.learners.items():
            filt = self.filters[motor]
            r1, r2, cs = learner.value(0), learner.value(1), learner.value(2)
            now = (
                filt.net.winding_housing_resistance_k_per_w,
                filt.net.housing_ambient_resistance_k_per_w,
                filt.net.housing_capacity_j_per_k,
            )
            if any(abs(v / n - 1.0) > fraction for v, n in zip((r1, r2, cs), now, strict=True)):
                filt.retune(r1, r2, cs)
                for run, k in zip(self.open_loop[motor], self._envelope_scales, strict=True):
                    run.retune(r1 * k, r2 * k, cs * k)
            std = learner.winding_std_k
            if motor in faulted or not math.isfinite(std):
                std = self.winding_std_k(motor)
            one, two = learner.learned(0), learner.learned(1)
            learned |= {
                f"winding_std_{motor}_k": std,
                f"winding_housing_resistance_{motor}_k_per_w": one.value,
                f"winding_housing_resistance_std_{motor}_k_per_w": one.std,
                f"housing_ambient_resistance_{motor}_k_per_w": two.value,
                f"housing_ambient_resistance_std_{motor}_k_per_w": two.std,
                f"housing_capacity_{motor}_j_per_k": cs,
            }
        return WindingEstimate(*reported, **learned)

    def _retune_housing(self) -> None:
        """Step the filter and its envelope runs with the adapted R_th2,mod once it is known
        (σ within the adaptation's settled level) and has moved by RETUNE_FRACTION."""
        assert self.adaptation is not None
        for motor, tracker in self.adaptation.trackers.items():
            filt = self.filters[motor]
            adapted = tracker.resistance_k_per_w
            current = filt.net.housing_ambient_resistance_k_per_w
            settled = tracker.relative_std <= self.adaptation.tuning.settled_std
            if settled and abs(adapted / current - 1.0) > RETUNE_FRACTION:
                filt.retune_housing(adapted)
                for run, k in zip(self.open_loop[motor], self._envelope_scales, strict=True):
                    run.retune_housing(adapted * k)

    def pop_events(self) -> list[ControlEvent]:
        """The adaptation's and the mismatch test's events since the last call (the simulator
        books them)."""
        adapted = self.adaptation.pop_events() if self.adaptation is not None else []
        learned = self.learning.pop_events() if self.learning is not None else []
        return adapted + learned + self.mismatch.pop_events()

    def _correct(self, t_s: float, m: Measurement, h: float) -> None:
        """Screen the flange samples that are new and fold the usable ones in."""
        monitor = self.monitor
        values = {"front": m.flange_temperature_front_c, "rear": m.flange_temperature_rear_c}
        times = {"front": m.flange_sample_time_front_s, "rear": m.flange_sample_time_rear_s}
        usable: dict[str, bool] = {}
        for motor in MOTORS:
            new = monitor.check_timing(motor, t_s, times[motor], h)
            if new and not monitor.faulted(motor):
                usable[motor] = monitor.screen(motor, t_s, values[motor])
        # the pair test first: a swap of very different temperatures also trips the gates
        if usable.get("front") and usable.get("rear"):
            pf, sf = self.filters["front"].innovation(self.noise_var_k2)
            pr, sr = self.filters["rear"].innovation(self.noise_var_k2)
            if monitor.check_swap(t_s, (values["front"], values["rear"]), (pf, pr), (sf, sr)):
                usable = {}
        for motor, ok in usable.items():
            if not ok or monitor.faulted(motor):
                continue
            filt = self.filters[motor]
            value = values[motor]
            r = self.noise_var_k2 + self._age_variance(motor, t_s - times[motor])
            pred, s = filt.innovation(r)
            previous = self._last_reading[motor]
            change = pred - previous if math.isfinite(previous) else 0.0
            band = tuple(run.x[2] for run in self.open_loop[motor]) if self._anchored else None
            if monitor.check_consistency(motor, t_s, value, pred, s, change, band):
                self.mismatch.observe(motor, t_s, m.position_m, value - pred, s)
                filt.update(value, r)
            else:
                self.rejected_samples[motor] += 1
            self._last_reading[motor] = filt.x[2]

    def _fuse_winding_readings(self, m: Measurement) -> None:
        """Fold in the winding thermometer's new readings (taken while clamped); a reading more
        than :data:`WINDING_READING_GATE` innovation σ off is not used."""
        if not m.winding_reading_time_s > self._winding_reading_time_s:
            return
        self._winding_reading_time_s = m.winding_reading_time_s
        readings = {"front": m.winding_reading_front_c, "rear": m.winding_reading_rear_c}
        for motor, value in readings.items():
            filt = self.filters[motor]
            if not math.isfinite(value) or self.monitor.faulted(motor):
                continue
            s = filt.p[0][0] + self.winding_reading_var_k2
            if abs(value - filt.x[0]) <= WINDING_READING_GATE * math.sqrt(s):
                filt.update_winding(value, self.winding_reading_var_k2)

    def _remember(self, t_s: float, h: float) -> None:
        """Enter a faulted motor's fallback; keep the rollback window's history."""
        monitor = self.monitor
        window = self.tuning.rollback_window_s
        for motor in MOTORS:
            if monitor.faulted(motor) and motor not in self._fallback_since:
                self._enter_fallback(motor, t_s)
            history = self._history[motor]
            history.append(
                (t_s, self.filters[motor].snapshot(), self._inputs[motor] if h > 0.0 else None)
            )
            while history[0][0] < t_s - window:
                history.popleft()

    def _age_variance(self, motor: str, age_s: float) -> float:
        """Extra variance [K²] for a sample older than now: (rate of T_f · age)²."""
        if age_s <= 1e-9 or self.sensor.time_constant_s <= 0.0:
            return 0.0
        x = self.filters[motor].x
        rate = (x[1] - x[2]) / self.sensor.time_constant_s
        return (rate * age_s) ** 2

    def _predict(self, h: float, command: Command, m: Measurement) -> None:
        pos = m.position_m
        if math.isfinite(pos) and math.isfinite(self._position):
            mean_speed = abs(pos - self._position) / h
        else:
            mean_speed = 0.5 * abs(self._speed + m.speed_m_per_s)
        self._position, self._speed = pos, m.speed_m_per_s
        omega = self.dt.motor_speed_per_speed_rad_per_m * mean_speed
        i_front, i_rear = self._rms_currents(command, m)
        self._inputs = {
            motor: (h, current, unit.friction_torque_n_m * omega, *self._air(motor, h, m, speed))
            for motor, unit, current, speed in (
                ("front", self.dt.front, i_front, mean_speed),
                ("rear", self.dt.rear, i_rear, mean_speed),
            )
        }
        for motor in MOTORS:
            self.filters[motor].predict(*self._inputs[motor])
            for run in self.open_loop[motor]:
                run.predict_mean(*self._inputs[motor])

    def _air(self, motor: str, h: float, m: Measurement, speed: float) -> tuple[float, float]:
        """(ambient [°C], R_th2's wind factor) of the step that ended at ``m``: the measured
        ambient in still air, or the weather's at the step's start on the estimated housing
        (the same function of time as the plant's, sun as the sol-air ambient)."""
        if self.air is None:
            return m.ambient_temperature_c, 1.0
        net = self._units[motor].thermal
        stepped, ambient = self.air.network(
            m.time_s - h, net, self.filters[motor].x[1], speed, m.slope_angle_rad
        )
        ratio = stepped.housing_ambient_resistance_k_per_w / net.housing_ambient_resistance_k_per_w
        return ambient, ratio

    # ------------------------------------------------------------------ fallback
    def _enter_fallback(self, motor: str, t_s: float) -> None:
        """Roll back to before the fault was suspected; model-only runs from there on.

        The filter and its envelope runs (thermal parameters at the ends of their uncertainty)
        restart from the last state known to be good and are re-propagated, without updates,
        through the inputs recorded since.
        """
        since = min(r.suspect_since_s for r in self.monitor.log if r.motor == motor)
        good_time, self._fallback_base[motor] = rollback(
            self._history[motor],
            since,
            self._t_start + self.tuning.band_settle_s,
            self.filters[motor],
            self.open_loop[motor],
            self._inputs.get(motor),
            t_s,
        )
        good = self.monitor.last_good_time_s(motor)
        if math.isfinite(good):
            good_time = min(good_time, good)
        self._fallback_since[motor] = good_time

    def _reported(self, motor: str, t_s: float) -> tuple[float, float]:
        filt = self.filters[motor]
        since = self._fallback_since.get(motor)
        if since is None:
            return filt.x[0], filt.x[1]
        runs = self.open_loop[motor]
        t = self.tuning
        growth = min(
            t.fallback_margin_rate_k_per_s * max(t_s - since, 0.0), t.fallback_margin_max_k
        )
        base_w, base_s = self._fallback_base[motor]
        tw = max(filt.x[0], *(run.x[0] for run in runs)) + base_w + growth
        ts = max(filt.x[1], *(run.x[1] for run in runs)) + base_s + growth
        return tw, ts
