"""Calibration of a robot's motor thermal parameters from its logs (issue 13).

``linewalk calibrate LOG... --robot ROBOT.toml --out FITTED.toml`` fits, per motor, R_th1,
R_th2,mod, C_w, C_s and the no-load current I_0 to the flange readings of simulator traces or
the ground station's history, and writes a robot file the simulator loads (its two motor files
beside it) with a report of confidence intervals and identifiability.

Modules: :mod:`~linewalk.running.calibrate.signals` (a log's columns → per-step inputs, missing
signals named), :mod:`~linewalk.running.calibrate.segments` (a log cut at gaps, reboots and missing
inputs; :mod:`~linewalk.running.calibrate.bridge` fills single missing cells),
:mod:`~linewalk.running.calibrate.model` (the parameters ↔ a motor record, the log
replayed through the plant's thermal step, chopper waveform and sensor lag),
:mod:`~linewalk.running.calibrate.fit` (least squares with nuisance parameters, covariance),
:mod:`~linewalk.running.calibrate.report` (identifiability, the verdict) and
:mod:`~linewalk.running.calibrate.output` (the fitted robot and motor files). Reading the files is at
the edge, :mod:`linewalk.edge.io.calibration_log`.
"""

from __future__ import annotations

from linewalk.running.calibrate.fit import MotorFit, fit_motor
from linewalk.running.calibrate.model import PARAMETERS, ThermalValues
from linewalk.running.calibrate.output import Calibration, calibrate, write_calibration
from linewalk.running.calibrate.report import IDENTIFIED, MotorReport, motor_report, render_text
from linewalk.running.calibrate.segments import Split, split
from linewalk.running.calibrate.signals import LogError, LogTable, MotorSignals, Segment, segment

__all__ = [
    "IDENTIFIED",
    "PARAMETERS",
    "Calibration",
    "LogError",
    "LogTable",
    "MotorFit",
    "MotorReport",
    "MotorSignals",
    "Segment",
    "Split",
    "ThermalValues",
    "calibrate",
    "fit_motor",
    "motor_report",
    "render_text",
    "segment",
    "split",
    "write_calibration",
]
