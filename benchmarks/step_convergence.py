"""How far the 0.5 s reference is from itself at other steps (issue 12's longer-step target).

Issue 12 asks for a mode with longer exact steps that agrees with the 0.5 s run within 0.05 K
(peak winding temperatures, largest |ΔT|) and 0.1 % of energy. This benchmark measures how much
those figures move when the step alone changes, shorter as well as longer, on the batch engine
(which equals ``simulate()`` to the bit, ``tests/running/test_batch_agreement.py``): scenarios of the
reference mission (ambient × mass), each run at steps from 2 s down to ``--finest`` s.

For each strategy and step it prints the largest difference over the scenarios from the 0.5 s
run and from the finest run. A figure that moves by more than the tolerance between 0.5 s and
0.25 s, or whose 0.5 s value is further than the tolerance from the finest run, cannot be
matched within that tolerance by any method that converges as the step shrinks: the 0.5 s
run's own discretisation (and, for the paper's rule, the instants its hysteresis switches at)
is of that size.

The last line: ``0.5 s run from the finest run, worst over strategies: X K, Y %``.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

from linewalk.core.mission import load_mission
from linewalk.running.batch import Scenario, run_batch

ROOT = Path(__file__).resolve().parents[1]
TEMPERATURES = (
    "peak_winding_temperature_front_c",
    "peak_winding_temperature_rear_c",
    "max_abs_winding_temperature_difference_k",
)
ENERGIES = ("energy_to_battery_wh", "battery_charge_drawn_wh")


def figures(mission, strategy: str, step_s: float, grid) -> dict[str, np.ndarray]:
    scenarios = [
        Scenario(mission, strategy, ambient_c=a, step_s=step_s, robot={"mass_kg": m})
        for a, m in grid
    ]
    results = run_batch(scenarios)
    for r in results:
        if r.error:
            raise RuntimeError(f"{strategy} at {step_s} s: {r.error}")
    return {k: np.array([r.summary[k] for r in results]) for k in (*TEMPERATURES, *ENERGIES)}


def distance(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[float, float]:
    """(largest temperature difference [K], largest relative energy difference [%]); an
    energy that is zero in both runs (servo recovers none) counts as equal."""
    temp = max(float(np.max(np.abs(a[k] - b[k]))) for k in TEMPERATURES)
    rel = 0.0
    for k in ENERGIES:
        scale = np.maximum(np.abs(b[k]), 1e-12)
        rel = max(rel, float(np.max(np.where(b[k] == a[k], 0.0, np.abs(a[k] - b[k]) / scale))))
    return temp, 100.0 * rel


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default=str(ROOT / "examples" / "reference-114-119.toml"))
    parser.add_argument("--strategies", default="servo,baseline,paper")
    parser.add_argument("--finest", type=float, default=0.03125, help="finest step [s]")
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    grid = list(itertools.product(np.linspace(15.0, 45.0, 4), (35.0, 45.0)))
    steps = [2.0, 1.0, 0.5]
    while steps[-1] / 2.0 >= args.finest - 1e-12:
        steps.append(steps[-1] / 2.0)
    print(f"{len(grid)} scenarios a run (ambients 15–45 °C × masses 35, 45 kg), steps {steps} s")
    worst_t, worst_e = 0.0, 0.0
    for strategy in args.strategies.split(","):
        runs = {h: figures(mission, strategy, h, grid) for h in steps}
        base, finest = runs[0.5], runs[steps[-1]]
        print(f"{strategy}:")
        print("   step [s]   from 0.5 s: K, % of energy   from the finest: K, % of energy")
        for h in steps:
            t5, e5 = distance(runs[h], base)
            tf, ef = distance(runs[h], finest)
            print(f"  {h:9.5f}   {t5:10.3f} {e5:10.3f}         {tf:10.3f} {ef:10.3f}")
        t, e = distance(base, finest)
        worst_t, worst_e = max(worst_t, t), max(worst_e, e)
    print(f"0.5 s run from the finest run, worst over strategies: {worst_t:.3f} K, {worst_e:.3f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
