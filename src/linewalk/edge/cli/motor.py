"""The motor and preset commands: derating, heating and presets (their parsers and what they
do)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from linewalk.core.params import presets
from linewalk.core.params.records import MotorParams
from linewalk.core.params.weather import MAX_IRRADIANCE_W_PER_M2, MAX_WIND_SPEED_M_PER_S
from linewalk.edge.cli.common import (
    EXIT_OK,
    BadInput,
    DefaultsHelpFormatter,
    at_most,
    finite,
    non_negative,
    positive,
)

#: ambient range of the derating curves [°C] (paper Fig. 7) and its resolution [K]
DERATING_AMBIENT_RANGE_C = (-30.0, 140.0)
DERATING_AMBIENT_STEP_K = 1.0
#: default heating currents, as multiples of the motor's datasheet nominal current
HEATING_CURRENT_MULTIPLES = (0.5, 1.0, 1.5, 2.0)
#: default mounting factors of the derating curves (R_th2,mod = f·R_th2)
DERATING_MOUNTING_FACTORS = (1.0, 0.5)


def _motor(name_or_path: str) -> MotorParams:
    motor: MotorParams = presets.load("motor", name_or_path, Path.cwd())
    return motor


def _weather(args: argparse.Namespace, motor: Any) -> Any:
    """(housing, wind [m/s], sun [W/m²]) from --wind-m-per-s and --irradiance-w-per-m2, or None
    in still air without sun (the datasheet's R_th2)."""
    if args.wind_m_per_s == 0.0 and args.irradiance_w_per_m2 == 0.0:
        return None
    from linewalk.core.models.housing import HousingSurface

    surface = HousingSurface.calibrated(presets.load("housing", args.housing), motor)
    return surface, args.wind_m_per_s, args.irradiance_w_per_m2


def _weather_text(args: argparse.Namespace) -> str:
    if args.wind_m_per_s == 0.0 and args.irradiance_w_per_m2 == 0.0:
        return ""
    return (
        f", wind {args.wind_m_per_s:g} m/s across the axis, sun {args.irradiance_w_per_m2:g} W/m²"
    )


def _conditions(args: argparse.Namespace) -> str:
    """The wind and sun of a motor curve, for its figure's title."""
    from linewalk.edge.io.plots.motor import STILL_AIR

    if args.wind_m_per_s == 0.0 and args.irradiance_w_per_m2 == 0.0:
        return STILL_AIR
    return (
        f"wind {args.wind_m_per_s:g} m/s across the axis, sun {args.irradiance_w_per_m2:g} W/m² "
        f"(housing {args.housing})"
    )


def _cmd_derating(args: argparse.Namespace) -> int:
    from linewalk.edge.io.export import derating_table, motor_datasheet_residual, write_table_csv
    from linewalk.edge.io.plots import plot_derating

    motor = _motor(args.motor)
    factors = args.mounting_factor or list(DERATING_MOUNTING_FACTORS)
    low, high = DERATING_AMBIENT_RANGE_C
    ambients = np.arange(low, high + 1e-9, DERATING_AMBIENT_STEP_K)
    weather = _weather(args, motor)
    table = derating_table(motor, factors, ambients, args.motor_speed_rad_per_s, weather)
    out = Path(args.out)
    write_table_csv(table, out / "derating.csv")
    if not args.no_plots:
        plot_derating(
            motor,
            out / "derating.png",
            factors,
            table,
            args.motor_speed_rad_per_s,
            _conditions(args),
        )
    residual = motor_datasheet_residual(motor, args.motor_speed_rad_per_s)
    p0 = float(table["no_load_loss_w"].iloc[0])
    print(
        f"{motor.name}: derating with ambient, P_0 = {p0:.3f} W (no-load loss at "
        f"{'nominal speed' if args.motor_speed_rad_per_s is None else f'{args.motor_speed_rad_per_s:g} rad/s'})"
        + _weather_text(args)
    )
    print(
        f"  datasheet residual at 25 °C: modelled I_N = {residual.modelled_nominal_current_a:.4f} A, "
        f"datasheet {residual.datasheet_nominal_current_a:.4f} A, "
        f"relative residual {100.0 * residual.relative_residual:+.2f} %"
    )
    print(
        f"  eq. 5 as printed (copper only): T_max − 25 °C = {residual.eq5_left_k:.1f} K vs "
        f"(R_th1 + R_th2)·R(T_max)·I_N² = {residual.eq5_right_k:.1f} K"
    )
    for factor in factors:
        rows = table[table["housing_ambient_thermal_resistance_factor"] == float(factor)]
        picks = []
        for ambient in (25.0, 40.0, 60.0, 100.0):
            row = rows[np.isclose(rows["ambient_temperature_c"], ambient)]
            if len(row):
                picks.append(
                    f"{ambient:g} °C: {float(row['rated_current_a'].iloc[0]):.2f} A "
                    f"(k_a {float(row['k_a'].iloc[0]):.3f})"
                )
        print(f"  R_th2,mod = {factor:g}·R_th2 — " + ", ".join(picks))
    print(f"written to {out}")
    return EXIT_OK


#: the longest heating curve [s]: 11.6 days, hundreds of times a motor's housing time
#: constant (some 1,000-2,000 s for these motors): every curve is at its steady state long before
HEATING_MAX_DURATION_S = 1.0e6
#: the shortest output step [s], as a mission's (:data:`linewalk.core.mission.MIN_STEP_S`); each
#: step is exact, so a shorter one only adds rows
HEATING_MIN_STEP_S = 0.01
#: the most rows a heating curve may have (duration / step), per current: 100,000 rows already
#: draw every curve finer than a plot can show, and 1e12 s / 2 s once asked for 3.6 TiB
HEATING_MAX_SAMPLES = 100_000


def _check_heating_input(
    args: argparse.Namespace, motor: MotorParams, currents: Sequence[float]
) -> None:
    """The heating command's duration, step, their samples and currents, within bounds."""
    if args.duration_s > HEATING_MAX_DURATION_S:
        raise BadInput(
            f"--duration-s {args.duration_s:g} s: expected at most {HEATING_MAX_DURATION_S:g} s "
            "(every curve reaches its steady state, or its runaway, within hours)"
        )
    if args.step_s < HEATING_MIN_STEP_S:
        raise BadInput(
            f"--step-s {args.step_s:g} s: expected at least {HEATING_MIN_STEP_S:g} s (each step "
            "is exact; a shorter one only adds rows)"
        )
    if args.step_s > args.duration_s:
        raise BadInput(
            f"--step-s {args.step_s:g} s is longer than --duration-s {args.duration_s:g} s"
        )
    samples = math.ceil(args.duration_s / args.step_s - 1e-9)
    if samples > HEATING_MAX_SAMPLES:
        raise BadInput(
            f"--duration-s {args.duration_s:g} s / --step-s {args.step_s:g} s = {samples:,} "
            f"samples per current: expected at most {HEATING_MAX_SAMPLES:,} (a longer step)"
        )
    # the most a motor draws: at standstill, at its nominal voltage, with the winding at its
    # reference temperature (the datasheet's starting current)
    starting_a = motor.nominal_voltage_v / motor.terminal_resistance_ohm
    for current in currents:
        if current > starting_a:
            raise BadInput(
                f"--current-a {current:g} A: expected at most {motor.name}'s starting current "
                f"U_N/R = {motor.nominal_voltage_v:g} V / {motor.terminal_resistance_ohm:g} Ω "
                f"= {starting_a:.3g} A (what it draws at standstill at its nominal voltage)"
            )


def _cmd_heating(args: argparse.Namespace) -> int:
    from linewalk.edge.io.export import heating_table, write_table_csv
    from linewalk.edge.io.plots import plot_heating

    motor = _motor(args.motor)
    currents = args.current_a or [m * motor.nominal_current_a for m in HEATING_CURRENT_MULTIPLES]
    _check_heating_input(args, motor, currents)
    table = heating_table(
        motor,
        currents,
        args.ambient_c,
        args.duration_s,
        args.step_s,
        args.mounting_factor,
        args.motor_speed_rad_per_s,
        weather=_weather(args, motor),
    )
    out = Path(args.out)
    write_table_csv(table, out / "heating.csv")
    if not args.no_plots:
        plot_heating(
            motor,
            out / "heating.png",
            currents,
            args.ambient_c,
            args.duration_s,
            table,
            args.motor_speed_rad_per_s,
            args.mounting_factor,
            _conditions(args),
        )
    runaway_a = float(table["runaway_current_a"].iloc[0])
    print(
        f"{motor.name}: constant-current heating from {args.ambient_c:g} °C ambient, "
        f"R_th2,mod = {args.mounting_factor:g}·R_th2, P_0 = {float(table['no_load_loss_w'].iloc[0]):.3f} W; "
        f"thermal runaway above {runaway_a:.3f} A"
        + (" in still air" + _weather_text(args) if _weather_text(args) else "")
    )
    t_max = motor.max_winding_temperature_c
    for current, group in table.groupby("current_a", sort=False):
        tw = group["winding_temperature_c"].to_numpy()
        over = np.nonzero(tw >= t_max)[0]
        reach = (
            f", T_max {t_max:g} °C after {float(group['time_s'].iloc[over[0]]):.0f} s"
            if over.size
            else ""
        )
        steady = float(group["steady_winding_temperature_c"].iloc[0])
        state = (
            "runaway (no steady state)"
            if bool(group["runaway"].iloc[0])
            else f"steady {steady:.1f} °C"
            if math.isfinite(steady)
            else "steady state not computed in wind and sun"
        )
        print(
            f"  {current:7.3f} A: {tw[-1]:7.1f} °C at {float(group['time_s'].iloc[-1]):.0f} s, "
            f"{state}{reach}"
        )
    print(f"written to {out}")
    return EXIT_OK


def _cmd_presets(args: argparse.Namespace) -> int:
    for kind in presets.KINDS:
        print(f"{kind}:")
        for name in presets.available(kind):
            record: Any = presets.load(kind, name)
            print(f"  {name:<16} {record.name}")
    return EXIT_OK


# ---------------------------------------------------------------- parsers


def add_motor_parsers(sub: Any) -> None:
    """The motor commands' parsers (on the command line's subparsers): derating, heating,
    presets."""
    _add_derating_parser(sub)
    _add_heating_parser(sub)
    p = sub.add_parser(
        "presets", help="list the bundled presets", formatter_class=DefaultsHelpFormatter
    )
    p.set_defaults(handler=_cmd_presets)


def _motor_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--motor",
        required=True,
        metavar="PRESET",
        help="motor preset name (see 'linewalk presets') or a motor TOML file",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument(
        "--motor-speed-rad-per-s",
        type=non_negative,
        metavar="X",
        help="motor speed for the no-load loss P_0 = k_t·I_0·ω [rad/s] "
        "(default: the datasheet's nominal speed; 0: no P_0)",
    )
    p.add_argument(
        "--wind-m-per-s",
        type=at_most(MAX_WIND_SPEED_M_PER_S, "m/s", "beyond any line's design wind"),
        default=0.0,
        metavar="X",
        help="wind across the motor axis [m/s] (CIGRE TB 601 on the housing; 0: still air)",
    )
    p.add_argument(
        "--irradiance-w-per-m2",
        type=at_most(MAX_IRRADIANCE_W_PER_M2, "W/m²", "above the solar constant, 1361 W/m²"),
        default=0.0,
        metavar="X",
        help="sunshine on the housing [W/m²] (TB 601's I_T)",
    )
    p.add_argument(
        "--housing", default="re40", metavar="NAME", help="housing preset (with wind or sun)"
    )
    p.add_argument("--no-plots", action="store_true", help="write the CSV only")


def _add_derating_parser(sub: Any) -> None:
    p = sub.add_parser(
        "derating",
        help="rated current and torque against ambient (paper Fig. 7)",
        formatter_class=DefaultsHelpFormatter,
        description="Write derating.csv and derating.png: I_N, M_N, k_a and k_m "
        "against ambient for each mounting factor, and print the datasheet residual.",
    )
    _motor_flags(p)
    p.add_argument(
        "--mounting-factor",
        type=positive,
        action="extend",
        nargs="+",
        metavar="F",
        help="R_th2,mod = F·R_th2; repeat or list several "
        f"(default: {' '.join(f'{f:g}' for f in DERATING_MOUNTING_FACTORS)})",
    )
    p.set_defaults(handler=_cmd_derating)


def _add_heating_parser(sub: Any) -> None:
    p = sub.add_parser(
        "heating",
        help="winding temperature for constant currents (paper Fig. 5)",
        formatter_class=DefaultsHelpFormatter,
        description="Write heating.csv and heating.png: winding and housing "
        "temperature against time for constant RMS currents.",
    )
    _motor_flags(p)
    p.add_argument(
        "--current-a",
        type=non_negative,
        action="extend",
        nargs="+",
        metavar="I",
        help="constant RMS current(s) [A]; repeat or list several (default: "
        f"{', '.join(f'{m:g}' for m in HEATING_CURRENT_MULTIPLES)} × nominal current)",
    )
    p.add_argument(
        "--ambient-c",
        type=finite,
        default=25.0,
        metavar="X",
        help="ambient temperature [°C] (default: %(default)s)",
    )
    p.add_argument(
        "--duration-s",
        type=positive,
        default=7200.0,
        metavar="X",
        help="simulated time [s] (default: %(default)s)",
    )
    p.add_argument(
        "--step-s",
        type=positive,
        default=2.0,
        metavar="X",
        help="output step [s]; each step is exact (default: %(default)s)",
    )
    p.add_argument(
        "--mounting-factor",
        type=positive,
        default=1.0,
        metavar="F",
        help="R_th2,mod = F·R_th2 (default: %(default)s)",
    )
    p.set_defaults(handler=_cmd_heating)
