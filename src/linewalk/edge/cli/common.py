"""What the commands share: exit codes, defaults, the help formatter, argument types and the
outputs of a run. Split out of :mod:`linewalk.edge.cli.main`."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path

from linewalk.core.mission import Mission
from linewalk.core.params import presets
from linewalk.core.params.records import MotorParams
from linewalk.running.sim.result import SimulationResult

EXIT_OK = 0
EXIT_BAD_INPUT = 2
#: `linewalk plan`: the optimum holds only by a slack on a hard limit (the check's "not feasible")
EXIT_PLAN_INFEASIBLE = 4
#: ambient range of the derating curves [°C] (paper Fig. 7) and its resolution [K]
DERATING_AMBIENT_RANGE_C = (-30.0, 140.0)
DERATING_AMBIENT_STEP_K = 1.0
#: default heating currents, as multiples of the motor's datasheet nominal current
HEATING_CURRENT_MULTIPLES = (0.5, 1.0, 1.5, 2.0)
#: default mounting factors of the derating curves (R_th2,mod = f·R_th2)
DERATING_MOUNTING_FACTORS = (1.0, 0.5)


class _BadInput(Exception):
    """A command line value that parses but makes no sense (reported like a ParameterError)."""


class DefaultsHelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help ends with its default, unless it names one already or is required."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.required or "(default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


# ---------------------------------------------------------------- helpers


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def _positive(text: str) -> float:
    value = _finite(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must be positive")
    return value


def _non_negative(text: str) -> float:
    value = _finite(text)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"{text!r} must not be negative")
    return value


def _at_most(high: float, unit: str, why: str) -> Callable[[str], float]:
    """An argparse type: a non-negative number at most ``high`` [unit] (``why`` says why)."""

    def parse(text: str) -> float:
        value = _non_negative(text)
        if value > high:
            raise argparse.ArgumentTypeError(
                f"{text!r} {unit}: expected at most {high:g} {unit} ({why})"
            )
        return value

    return parse


def _progress_wanted(args: argparse.Namespace) -> bool:
    return not args.no_progress and sys.stderr.isatty()


def _paper_thresholds(mission: Mission) -> tuple[float, float]:
    paper = mission.config.paper
    return paper.temperature_difference_limit_k, paper.temperature_difference_release_k


def _run_outputs(
    result: SimulationResult, mission: Mission, out_dir: Path, plots: bool
) -> dict[str, Path]:
    """write_run plus, if asked, temperatures.png and controls.png."""
    from linewalk.edge.io.export import write_run

    written = write_run(result, out_dir)
    if plots:
        from linewalk.edge.io.plots import plot_controls, plot_temperatures

        limit, release = _paper_thresholds(mission)
        written["temperatures.png"] = plot_temperatures(
            result, out_dir / "temperatures.png", limit, release
        )
        written["controls.png"] = plot_controls(result, out_dir / "controls.png")
    return written


def _print_summary(result: SimulationResult, out_dir: Path) -> None:
    s = result.summary()
    events = ", ".join(f"{k} ×{n}" for k, n in s["event_counts"].items()) or "none"
    print(
        f"{s['mission']}: strategy '{s['strategy']}', ambient {s['ambient_temperature_c']:g} °C, "
        f"step {s['step_s']:g} s — {'completed' if s['completed'] else 'NOT completed'} "
        f"in {s['mission_time_s']:.0f} s"
    )
    print(
        f"  peak winding temperature  front {s['peak_winding_temperature_front_c']:.1f} °C, "
        f"rear {s['peak_winding_temperature_rear_c']:.1f} °C"
    )
    print(
        f"  |ΔT| front − rear         max {s['max_abs_winding_temperature_difference_k']:.2f} K, "
        f"final {s['final_abs_winding_temperature_difference_k']:.2f} K"
    )
    print(
        f"  energy                    to battery {s['energy_to_battery_wh']:.3f} Wh, "
        f"brake resistor {s['energy_dissipated_brake_resistor_wh']:.3f} Wh, "
        f"final SOC {s['final_state_of_charge']:.3f}"
    )
    print(
        f"  thermal stops             {s['thermal_stop_count']} ({s['thermal_stop_time_s']:.0f} s)"
    )
    print(f"  energy audit residual     {s['energy_audit_residual_percent']:.3f} %")
    print(f"  events                    {events}")
    print(f"  written to                {out_dir}")


def _motor(name_or_path: str) -> MotorParams:
    motor: MotorParams = presets.load("motor", name_or_path, Path.cwd())
    return motor


#: what an operating-system error means for a path the command was given
_OS_ERRORS: tuple[tuple[type[OSError], str], ...] = (
    (FileNotFoundError, "not found (no such file or directory)"),
    (IsADirectoryError, "is a directory (expected a file)"),
    (NotADirectoryError, "a part of the path is a file, not a directory"),
    (FileExistsError, "a file is in the way (expected a directory, or a path to create one)"),
    (PermissionError, "permission denied"),
)


def os_error_message(error: OSError, args: argparse.Namespace) -> str:
    """One line for an OSError on a path: the path, what went wrong in words (not an
    ``[Errno …]``), and, for the output directory, the flag that named it."""
    path = error.filename if error.filename is not None else ""
    what = next(
        (text for kind, text in _OS_ERRORS if isinstance(error, kind)),
        (error.strerror or str(error)).lower(),
    )
    out = getattr(args, "out", None)
    if out is not None and path and str(path).startswith(str(out)):
        return f"--out {out}: cannot write the output there: {path}: {what}"
    if isinstance(error, FileNotFoundError):
        return f"file not found: {path or error}"
    return f"{path}: {what}" if path else what
