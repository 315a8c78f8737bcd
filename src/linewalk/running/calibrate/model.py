"""The motor's thermal parameters as calibration sees them (and the nuisance parameters of the
sensors, :mod:`linewalk.running.calibrate.fit`), and the log replayed through the plant's own
equations.

A candidate set of parameters becomes a :class:`~linewalk.core.params.records.MotorParams` record
(the form a robot file stores) and from it the :class:`~linewalk.core.drivetrain.MotorUnit` the
simulator builds (:func:`linewalk.core.drivetrain.motor_unit`); the log's steps then go through
:func:`linewalk.core.models.thermal.step` and the flange sensor's lag
:func:`linewalk.core.models.sensors.lag_update`, the plant's two functions: the calibrated model is
the simulator's model, not a copy of it.

On the rear chopper's rows (brake mode) the winding's heat is the plant's too: the series switch's
current waveform at the logged duty (:func:`linewalk.core.models.channels.chopper_waveform`) with the
peak current E/(R(T_w) + R_Z) that the back-EMF of the logged speed drives through the loop at the
replayed winding temperature, as the plant computes it at the start of each step. No measured
current is inverted there: the logged rear current is compared with this one instead (the rear
current sensor's gain and offset, :mod:`linewalk.running.calibrate.fit`).

Why numba, through :func:`linewalk.running.batch.generate.compile_functions`: a fit replays the
log some thousands of times (Jacobians, profile likelihood, held-out fit); the replay as plain
Python takes ≈ 0.1 s for 15,000 rows, compiled ≈ 1 ms. The compiled replay is generated from
the models' own source (nothing restated), and where numba is not installed (it is the
``linewalk[batch]`` extra) or a network has (nearly) repeated eigenvalues (the compiled kernel's
substitute returns NaN there), the same function runs as plain Python.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from linewalk.core.drivetrain import Drivetrain, MotorUnit, motor_unit
from linewalk.core.models import thermal
from linewalk.core.models.channels import chopper_waveform
from linewalk.core.models.motor import back_emf_v, winding_resistance_ohm
from linewalk.core.models.sensors import lag_update
from linewalk.core.models.thermal import ThermalNetwork, step
from linewalk.core.params.base import ParameterError
from linewalk.core.params.records import MotorParams
from linewalk.running.calibrate.signals import MotorSignals, Segment

#: the fitted parameters: name, unit, what it is
PARAMETERS: tuple[tuple[str, str, str], ...] = (
    ("winding_housing_resistance_k_per_w", "K/W", "R_th1, winding to housing"),
    ("housing_ambient_resistance_k_per_w", "K/W", "R_th2,mod, housing to ambient as mounted"),
    ("winding_capacity_j_per_k", "J/K", "C_w, winding"),
    ("housing_capacity_j_per_k", "J/K", "C_s, stator, housing and flange"),
    ("no_load_current_a", "A", "I_0, no-load loss k_t·I_0·|ω|"),
)
NAMES = tuple(name for name, _, _ in PARAMETERS)


#: the nuisance parameters: name, unit, meaning, the SensorAccuracyParams field of its prior σ
NUISANCES: tuple[tuple[str, str, str, str], ...] = (
    ("ambient_offset_k", "K", "ambient offset (true − logged)", "ambient_offset_std_k"),
    ("flange_offset_k", "K", "flange sensor offset (reading − true)", "flange_offset_std_k"),
    ("current_gain", "-", "current sensor gain − 1 (reading/true − 1)", "current_gain_std"),
    ("current_offset_a", "A", "current sensor offset (reading at 0 A)", "current_offset_std_a"),
)


@dataclass(frozen=True)
class Nuisance:
    """A fitted nuisance parameter: its value, posterior σ, prior σ, and whether at a bound."""

    name: str
    unit: str
    meaning: str
    value: float
    std: float
    prior_std: float
    at_bound: bool

    @property
    def z(self) -> float:
        """The value in prior σ (|z| > 3: implausible for the sensor as stated)."""
        return self.value / self.prior_std


@dataclass(frozen=True)
class ThermalValues:
    """One motor's fitted quantities (SI). R_th2,mod includes the mounting factor."""

    winding_housing_resistance_k_per_w: float
    housing_ambient_resistance_k_per_w: float
    winding_capacity_j_per_k: float
    housing_capacity_j_per_k: float
    no_load_current_a: float

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in NAMES])

    @classmethod
    def from_array(cls, values: np.ndarray) -> ThermalValues:
        return cls(*(float(v) for v in values))

    @classmethod
    def of_motor(cls, motor: MotorParams, housing_ambient_factor: float) -> ThermalValues:
        """The values a motor record and the robot's mounting factor give (the simulator's)."""
        return cls(
            motor.thermal_resistance_winding_housing_k_per_w,
            motor.thermal_resistance_housing_ambient_k_per_w * housing_ambient_factor,
            motor.winding_heat_capacity_j_per_k,
            motor.housing_heat_capacity_j_per_k,
            motor.no_load_current_a,
        )

    def motor(self, datasheet: MotorParams, housing_ambient_factor: float) -> MotorParams:
        """``datasheet`` with these thermal values, stored as the record stores them (R_th2 of
        the motor alone, time constants τ = C·R), validated like any motor file."""
        r2 = self.housing_ambient_resistance_k_per_w / housing_ambient_factor
        data = datasheet.model_dump()
        data.update(
            thermal_resistance_winding_housing_k_per_w=self.winding_housing_resistance_k_per_w,
            thermal_resistance_housing_ambient_k_per_w=r2,
            thermal_time_constant_winding_s=self.winding_capacity_j_per_k
            * self.winding_housing_resistance_k_per_w,
            thermal_time_constant_motor_s=self.housing_capacity_j_per_k * r2,
            no_load_current_a=self.no_load_current_a,
        )
        try:
            return MotorParams.model_validate(data)
        except ValueError as error:
            raise ParameterError(f"fitted {datasheet.name}: {error}") from None


@dataclass(frozen=True, slots=True)
class ChopperLoop:
    """The rear channel's constants its waveform needs: R_Z [Ω], the motor's inductance [H] and
    back-EMF constant k_e [V·s/rad], the PWM period [s] and the highest duty."""

    resistance_ohm: float
    inductance_h: float
    back_emf_constant_v_s_per_rad: float
    period_s: float
    max_duty: float

    @classmethod
    def of(cls, drivetrain: Drivetrain) -> ChopperLoop:
        chop = drivetrain.robot.brake_chopper
        rear = drivetrain.rear
        return cls(
            chop.resistance_ohm,
            rear.inductance_h,
            rear.torque_constant_n_m_per_a,
            1.0 / chop.pwm_frequency_hz,
            chop.max_duty,
        )


def chopper_current(
    net: ThermalNetwork,
    loop: ChopperLoop,
    winding_c: float,
    duty: float,
    motor_speed_rad_per_s: float,
    speed_spread: float,
) -> tuple[float, float]:
    """(mean [A], RMS² [A²]) of the rear chopper's current over a step: the waveform at ``duty``
    with the peak E/(R(T_w) + R_Z) at the step's mean motor speed; ``speed_spread`` = ⟨ω²⟩/⟨ω⟩²
    over the step (1 at a constant speed) carries the RMS's ∫v² as the plant integrates it."""
    resistance = winding_resistance_ohm(
        winding_c,
        net.resistance_ref_ohm,
        net.reference_temperature_c,
        net.temperature_coefficient_per_k,
    )
    total = resistance + loop.resistance_ohm
    wave = chopper_waveform(min(duty, loop.max_duty), loop.inductance_h / total, loop.period_s)
    peak = back_emf_v(loop.back_emf_constant_v_s_per_rad, motor_speed_rad_per_s) / total
    return wave.mean_per_peak * peak, wave.rms_sq_per_peak_sq * peak * peak * speed_spread


def replay_rows(
    net: Any,
    loop: Any,
    time_s: np.ndarray,
    ambient_c: np.ndarray,
    current_rms_sq_a2: np.ndarray,
    loss_w: np.ndarray,
    chopped: np.ndarray,
    duty: np.ndarray,
    motor_speed_rad_per_s: np.ndarray,
    speed_spread: np.ndarray,
    start: np.ndarray,
    sensor_time_constant_s: float,
    out: np.ndarray,
) -> None:
    """The replay's loop over plain arrays (compiled by :func:`replay`). ``start`` is (T_w, T_s,
    sensor) at row 0; ``out`` receives per row the flange sensor's state, T_w, T_s and, on the
    chopped rows (``chopped[k] > 0``), the chopper's mean and RMS current."""
    tw = start[0]
    ts = start[1]
    lag = start[2]
    out[0, 0] = lag
    out[0, 1] = tw
    out[0, 2] = ts
    out[0, 3] = 0.0
    out[0, 4] = 0.0
    for k in range(1, time_s.shape[0]):
        h = time_s[k] - time_s[k - 1]
        i2 = current_rms_sq_a2[k]
        mean = 0.0
        if chopped[k] > 0.0:
            mean, i2 = chopper_current(
                net, loop, tw, duty[k], motor_speed_rad_per_s[k], speed_spread[k]
            )
        res = step(net, tw, ts, math.sqrt(i2), ambient_c[k], h, loss_w[k])
        tw = res.winding_temperature_c
        ts = res.housing_temperature_c
        lag = lag_update(lag, ts, h, sensor_time_constant_s)
        out[k, 0] = lag
        out[k, 1] = tw
        out[k, 2] = ts
        out[k, 3] = mean
        out[k, 4] = math.sqrt(i2) if chopped[k] > 0.0 else 0.0


@dataclass(frozen=True)
class ReplayInputs:
    """One motor's inputs over a segment's rows (index k: the step ending at row k): times [s],
    ambient [°C], the RMS current² where it is measured [A²], the no-load loss [W], and for the
    rear chopper's rows a flag (1.0), the duty, the mean motor speed [rad/s] and its spread."""

    time_s: np.ndarray
    ambient_c: np.ndarray
    current_rms_sq_a2: np.ndarray
    loss_w: np.ndarray
    chopped: np.ndarray
    duty: np.ndarray
    motor_speed_rad_per_s: np.ndarray
    speed_spread: np.ndarray


@dataclass(frozen=True)
class Replay:
    """The model's flange sensor state, winding and housing temperatures [°C] at each row, and
    on the chopped rows the rear chopper's mean and RMS current [A] (0 elsewhere)."""

    flange_c: np.ndarray
    winding_c: np.ndarray
    housing_c: np.ndarray
    chopper_mean_a: np.ndarray
    chopper_rms_a: np.ndarray


_COMPILED: list[Any] = []  # [module] once built, [None] if numba is not there


def _compiled() -> Any:
    if not _COMPILED:
        try:
            from linewalk.running.batch.generate import compile_functions
            from linewalk.running.batch.substitutes import repeated_eigenvalue_step

            _COMPILED.append(
                compile_functions(
                    [replay_rows],
                    {"_linear2_step_expm": repeated_eigenvalue_step},
                    records_of=[ThermalNetwork, ChopperLoop],
                    tag="calibrate",
                )
            )
        except ImportError:  # numba is the linewalk[batch] extra
            _COMPILED.append(None)
    return _COMPILED[0]


def _as_record(module: Any, value: Any) -> Any:
    return getattr(module, type(value).__name__)(*dataclasses.astuple(value))


def replay(
    unit: MotorUnit,
    loop: ChopperLoop,
    inputs: ReplayInputs,
    start_c: tuple[float, float, float],
    sensor_time_constant_s: float,
    compiled: bool = True,
) -> Replay:
    """Run the log's steps through the plant's thermal step, chopper waveform and sensor lag
    from ``start_c`` = (winding, housing, sensor) at row 0 [°C]."""
    n = len(inputs.time_s)
    out = np.zeros((n, 5))
    args = (
        inputs.time_s,
        inputs.ambient_c,
        inputs.current_rms_sq_a2,
        inputs.loss_w,
        inputs.chopped,
        inputs.duty,
        inputs.motor_speed_rad_per_s,
        inputs.speed_spread,
        np.asarray(start_c, dtype=float),
        float(sensor_time_constant_s),
        out,
    )
    module = _compiled() if compiled else None
    if module is not None:
        module.replay_rows(_as_record(module, unit.thermal), _as_record(module, loop), *args)
    if module is None or not np.isfinite(out).all():
        replay_rows(unit.thermal, loop, *args)
    return Replay(out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4])


def replay_inputs(
    unit: MotorUnit,
    seg: Segment,
    sig: MotorSignals,
    ambient_offset_k: float = 0.0,
    current_gain: float = 0.0,
    current_offset_a: float = 0.0,
) -> ReplayInputs:
    """The replay's inputs of one motor over a segment, the measured currents corrected for the
    sensor (reading = (1 + gain)·I + offset) and the ambient for its offset."""
    chopped = sig.chopped_rows()
    measured = np.where(np.isfinite(sig.current_a) & ~chopped, sig.current_a, 0.0)
    current = np.maximum(measured - current_offset_a, 0.0) / (1.0 + current_gain)
    n = seg.rows
    return ReplayInputs(
        seg.time_s,
        seg.ambient_c + ambient_offset_k,
        current * current,
        unit.friction_torque_n_m * sig.motor_speed_rad_per_s,
        chopped.astype(float),
        sig.duty if sig.duty is not None else np.zeros(n),
        sig.motor_speed_rad_per_s,
        sig.speed_spread if sig.speed_spread is not None else np.ones(n),
    )


def unit_for(values: ThermalValues, datasheet: MotorParams, factor: float) -> MotorUnit:
    """The simulator's motor unit for these values (through the motor record)."""
    return motor_unit(values.motor(datasheet, factor), factor)


def slow_time_constant_s(unit: MotorUnit) -> float:
    """The network's slow time constant at rest [s] (the housing mode)."""
    slow = thermal.time_constants_s(unit.thermal)[1]
    return slow if math.isfinite(slow) else math.inf
