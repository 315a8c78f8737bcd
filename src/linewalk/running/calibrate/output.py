"""Calibrate a robot from log tables and write what the simulator loads: a robot file whose
motors are two fitted motor files beside it, and the report (Markdown and JSON)."""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from pathlib import Path

from linewalk.core.drivetrain import Drivetrain
from linewalk.core.models.thermometer import reading_std_k
from linewalk.core.params import presets
from linewalk.core.params.records import GearheadParams, MotorParams, RobotParams
from linewalk.running.calibrate.bridge import BRIDGE_ROWS
from linewalk.running.calibrate.fit import DEFAULT_THERMOMETER_STD_K, fit_motor
from linewalk.running.calibrate.model import (
    PARAMETERS,
    ChopperLoop,
    slow_time_constant_s,
    unit_for,
)
from linewalk.running.calibrate.report import (
    AT_BOUND,
    MIN_FLANGE_READINGS,
    MotorReport,
    Verdict,
    motor_report,
    render_text,
    verdict,
)
from linewalk.running.calibrate.segments import GAP_STEPS, MIN_SEGMENT_S, Split, split
from linewalk.running.calibrate.signals import MOTORS, LogError, LogTable, segment

#: the motor record's fields the calibration changes
FITTED_FIELDS = (
    "thermal_resistance_winding_housing_k_per_w",
    "thermal_resistance_housing_ambient_k_per_w",
    "thermal_time_constant_winding_s",
    "thermal_time_constant_motor_s",
    "no_load_current_a",
)


@dataclass(frozen=True)
class Calibration:
    """The datasheet robot, the fitted motors and the per-motor reports."""

    robot: RobotParams
    gearhead: GearheadParams
    datasheet: dict[str, MotorParams]
    fitted: dict[str, MotorParams]
    reports: dict[str, MotorReport]
    sources: tuple[str, ...]
    verdict: Verdict
    cuts: tuple[str, ...] = ()  # what was cut from the logs (gaps, reboots, missing inputs)

    def text(self) -> str:
        head = [f"Log segments: {c}" for c in self.cuts]
        body = render_text([self.reports[m] for m in MOTORS], list(self.sources), self.verdict)
        if not head:
            return body
        title, logs, rest = body.split("\n\n", 2)
        return "\n".join([title, "", logs, "", *head, "", rest])


def load_robot(
    robot: str | Path,
) -> tuple[RobotParams, dict[str, MotorParams], GearheadParams, Path | None]:
    """A robot (bundled name or file) with its motors and gearhead, resolved as missions do;
    also the robot file's folder (None for a bundled robot)."""
    text = str(robot)
    params: RobotParams = presets.load("robot", text)
    folder = Path(text).resolve().parent if text.endswith(".toml") else None
    base = folder if folder is not None else Path.cwd()
    motors = {
        "front": presets.load("motor", params.front_motor, base),
        "rear": presets.load("motor", params.rear_motor, base),
    }
    return params, motors, presets.load("gearhead", params.gearhead, base), folder


def calibrate(
    tables: list[LogTable],
    robot: str | Path,
    ambient_c: float | None = None,
    thermometer_std_k: float | None = None,
) -> Calibration:
    """Fit both motors of ``robot`` to the log tables (see :mod:`linewalk.running.calibrate`).

    ``thermometer_std_k``: σ of the winding thermometer's readings [K]; by default the robot's
    thermometer's (:func:`linewalk.core.models.thermometer.reading_std_k`), else
    :data:`~linewalk.running.calibrate.fit.DEFAULT_THERMOMETER_STD_K`."""
    params, motors, gear, _ = load_robot(robot)
    if thermometer_std_k is None:
        thermometer_std_k = _thermometer_std_k(params, motors["front"])
    drivetrain = Drivetrain.build(params, motors["front"], motors["rear"], gear)
    splits = [split(segment(table, drivetrain, ambient_c)) for table in tables]
    segments = [seg for part in splits for seg in part.segments]
    cuts = [note for table, part in zip(tables, splits, strict=True) for note in _cuts(table, part)]
    for motor in MOTORS:
        count = sum(seg.motors[motor].flange_count for seg in segments)
        if count < MIN_FLANGE_READINGS:
            raise LogError(
                f"{', '.join(t.source for t in tables)}: {count} usable "
                f"measured_flange_temperature_{motor}_c reading(s) (finite, one per sensor "
                f"sample period, in segments of {MIN_SEGMENT_S:g} s or more): expected at least "
                f"{MIN_FLANGE_READINGS} to fit the {motor} motor; no robot file written"
                + "".join(f"; {c}" for c in cuts)
            )
    factor = params.housing_ambient_thermal_resistance_factor
    fitted, reports = {}, {}
    loop = ChopperLoop.of(drivetrain)
    for motor in MOTORS:
        args = (
            motor,
            segments,
            motors[motor],
            factor,
            params.flange_sensor,
            thermometer_std_k,
            params.sensor_accuracy,
            loop,
        )
        fit = fit_motor(*args)
        held = fit_motor(*args, fit_fraction=HELD_OUT_FIT_FRACTION)
        fit = dataclasses.replace(
            fit, held_out_rms_k=held.held_out_rms_k, held_out_count=held.held_out_count
        )
        fitted[motor] = fit.values.motor(motors[motor], factor)
        tau = slow_time_constant_s(unit_for(fit.prior, motors[motor], factor))
        reports[motor] = motor_report(fit, tau)
    return Calibration(
        params,
        gear,
        motors,
        fitted,
        reports,
        tuple(table.source for table in tables),
        verdict([reports[m] for m in MOTORS], [c for c in cuts if "dropped" in c]),
        tuple(cuts),
    )


#: the held-out check fits the first 70 % of each segment and predicts the rest
HELD_OUT_FIT_FRACTION = 0.7


def _cuts(table: LogTable, part: Split) -> list[str]:
    """What :func:`split` cut from one table, in words (nothing for a log without cuts)."""
    why = [
        f"{count} {label}"
        for count, label in (
            (part.gaps, f"gap(s) longer than {GAP_STEPS:g} steps"),
            (part.reboots, "reboot(s) (a new boot_id)"),
            (part.missing_steps, "step(s) with a missing current, speed or ambient"),
        )
        if count
    ]
    bridged = (
        [
            f"{table.source}: {part.bridged} input cell(s) interpolated over runs of at most "
            f"{BRIDGE_ROWS} missing rows"
        ]
        if part.bridged
        else []
    )
    if not why:
        return bridged
    out = [f"{table.source}: {len(part.segments)} segment(s), cut at " + ", ".join(why), *bridged]
    if part.dropped_s > 0.0:
        out.append(
            f"{table.source}: {part.dropped_s:.0f} s of log dropped in segments shorter than "
            f"{MIN_SEGMENT_S:g} s"
        )
    return out


def _thermometer_std_k(robot: RobotParams, motor: MotorParams) -> float:
    p = robot.winding_thermometer
    if p is None:
        return DEFAULT_THERMOMETER_STD_K
    return reading_std_k(
        p.test_current_a,
        p.voltage_noise_std_v,
        p.voltage_resolution_v,
        motor.terminal_resistance_ohm,
        motor.copper_temperature_coefficient_per_k,
    )


def _motor_header(cal: Calibration, motor: str) -> str:
    rep = cal.reports[motor]
    lines = [
        f"{motor} motor of '{cal.robot.name}', thermal parameters FITTED by linewalk calibrate",
        "from: " + ", ".join(Path(s).name for s in cal.sources),
        "(fitted: R_th1, R_th2 of the motor alone = R_th2,mod / the robot's mounting factor,",
        "tau = C * R_th, no-load current; the rest is the datasheet's). 95 % intervals:",
    ]
    for (_, unit, meaning), p in zip(PARAMETERS, rep.parameters, strict=True):
        interval = (
            "[no interval]"
            if p.status == AT_BOUND
            else f"[{p.interval95[0]:.4g}, {p.interval95[1]:.4g}]"
        )
        lines.append(
            f"  {meaning}: {p.value:.5g} {unit} {interval} ({p.status}; datasheet {p.datasheet:.4g})"
        )
    lines += [f"WARNING: {w}" for w in rep.warnings]
    lines.append(f"verdict of the calibration: {cal.verdict.verdict}")
    return "\n".join(lines)


def _relative_ref(reference: str, folder: Path | None, out_dir: Path) -> str:
    """A robot's motor or gearhead reference, rewritten for a robot file in ``out_dir``."""
    if not reference.endswith(".toml"):
        return reference
    path = Path(reference)
    if not path.is_absolute():
        path = (folder or Path.cwd()) / path
    return os.path.relpath(path.resolve(), out_dir.resolve())


def write_calibration(
    cal: Calibration, out: str | Path, robot_folder: Path | None = None
) -> dict[str, Path]:
    """Write the fitted robot ``out`` (TOML), its motor files ``<stem>-front-motor.toml`` and
    ``<stem>-rear-motor.toml`` beside it, and ``<stem>-report.md`` / ``-report.json``."""
    out = Path(out)
    if out.suffix != ".toml":
        raise ValueError(f"--out {out}: expected a file name ending in .toml")
    out.parent.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    names = {}
    for motor in MOTORS:
        record = cal.fitted[motor]
        data = record.model_dump()
        data["name"] = f"{record.name}, fitted ({motor})"
        data["source"] = f"{record.source}; thermal values fitted by linewalk calibrate"
        data["estimates"] = sorted({*record.estimates, *FITTED_FIELDS})
        path = out.with_name(f"{out.stem}-{motor}-motor.toml")
        path.write_text(presets.dump_toml(data, _motor_header(cal, motor)), encoding="utf-8")
        names[motor] = path.name
        written[f"{motor}_motor"] = path
    robot = cal.robot.model_dump()
    robot["front_motor"], robot["rear_motor"] = names["front"], names["rear"]
    robot["gearhead"] = _relative_ref(cal.robot.gearhead, robot_folder, out.parent)
    robot["name"] = f"{cal.robot.name}, calibrated"
    robot["source"] = f"{cal.robot.source}; motors calibrated from logs (linewalk calibrate)"
    header = (
        f"'{cal.robot.name}' with its motors' thermal parameters fitted to logs by linewalk "
        f"calibrate.\nThe motors are {names['front']} and {names['rear']}; the report is "
        f"{out.stem}-report.md."
    )
    out.write_text(presets.dump_toml(robot, header), encoding="utf-8")
    written["robot"] = out
    return {**written, **write_report(cal, out)}


def write_report(cal: Calibration, out: str | Path) -> dict[str, Path]:
    """Write only ``<stem>-report.md`` and ``-report.json`` beside ``out`` (a refused
    calibration's: no robot file)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    report_md = out.with_name(f"{out.stem}-report.md")
    report_md.write_text(cal.text(), encoding="utf-8")
    written["report"] = report_md
    report_json = out.with_name(f"{out.stem}-report.json")
    document = {
        "sources": list(cal.sources),
        "log_segments": list(cal.cuts),
        "motors": {m: cal.reports[m].to_dict() for m in MOTORS},
        "verdict": cal.verdict.to_dict(),
    }
    report_json.write_text(json.dumps(document, indent=2, allow_nan=False), encoding="utf-8")
    written["report_json"] = report_json
    return written
