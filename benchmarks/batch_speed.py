"""Batch engine speed (issue 12): simulated scenario-seconds per wall-second for the paper's
strategy on the reference mission, and how cost and memory grow.

1. Throughput: ``--scenarios`` scenarios (ambient × mass × starting charge) advanced together
   on all cores (numba ``prange``), at the mission's 0.5 s step; the figure is the kernel's run
   (the envelopes, one per design and ambient, are built before and timed apart). CPU seconds
   are printed beside the wall seconds: on a shared machine the wall figure is what the
   others left over.
2. Longer steps: the same scenarios at longer steps, each compared with the 0.5 s run
   (largest difference of the peak winding temperatures and of the largest |ΔT| [K], of the
   energy to the battery and drawn from it [%]); a mode counts where it agrees within
   0.05 K and 0.1 %.
3. Cost and memory (item 5): wall time against the number of scenarios and against the
   mission's length (generated lines of growing span count), and the bytes each scenario
   holds in the kernel's arrays.

The last line is the figure of the fastest mode that agrees:
``simulated scenario-seconds per wall-second: N``.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from pathlib import Path

import numpy as np

from linewalk.core.mission import load_mission
from linewalk.core.units import joules_to_wh
from linewalk.running.batch import Scenario
from linewalk.running.batch import layout as lay
from linewalk.running.batch.engine import kernel, run_packed
from linewalk.running.batch.pack import pack

ROOT = Path(__file__).resolve().parents[1]
TEMPERATURE_TOL_K = 0.05
ENERGY_TOL = 1e-3


def scenarios(mission, n: int, step_s: float) -> list[tuple[int, Scenario]]:
    """n scenarios: 10 ambients × 10 masses × starting charges (100 designs and ambients)."""
    grid = itertools.product(
        np.linspace(15.0, 45.0, 10), np.linspace(35.0, 45.0, 10), np.linspace(0.5, 0.9, 10)
    )
    out = []
    for i, (ambient, mass, soc) in enumerate(itertools.islice(itertools.cycle(grid), n)):
        robot = {"mass_kg": float(mass), "battery": {"initial_state_of_charge": float(soc)}}
        out.append(
            (i, Scenario(mission, "paper", ambient_c=float(ambient), step_s=step_s, robot=robot))
        )
    return out


def timed(packed):
    wall, cpu = time.perf_counter(), time.process_time()
    out = run_packed(packed)
    return out, time.perf_counter() - wall, time.process_time() - cpu


def figures(out) -> dict[str, np.ndarray]:
    x, s = out["X"], out["S"]
    return {
        "peak_front": x[:, lay.X_PEAK_TWF],
        "peak_rear": x[:, lay.X_PEAK_TWR],
        "max_diff": x[:, lay.X_MAX_DIFF],
        "recovered": joules_to_wh(s[:, :, lay.S_RECOVERED].sum(axis=1)),
        "drawn": joules_to_wh(s[:, :, lay.E_BATTERY_DISCHARGED].sum(axis=1)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default=str(ROOT / "examples" / "reference-114-119.toml"))
    parser.add_argument("--scenarios", type=int, default=1000)
    parser.add_argument("--steps", default="1.0,2.0", help="longer steps to try [s]")
    parser.add_argument("--scaling", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    start = time.perf_counter()
    kernel()
    print(f"kernel compiled or loaded from numba's cache in {time.perf_counter() - start:.1f} s")
    import numba

    print(f"threads: {numba.get_num_threads()}; load average {os.getloadavg()[0]:.1f}")
    modes: dict[float, float] = {}
    base = None
    for h in [0.5, *(float(v) for v in args.steps.split(",") if v)]:
        start = time.perf_counter()
        packed, others = pack(scenarios(mission, args.scenarios, h))
        setup = time.perf_counter() - start
        if others:
            print(f"step {h} s: {len(others)} scenarios not covered ({others[0][2]})")
        run_packed(pack(scenarios(mission, 2, h))[0])  # warm-up
        out, wall, cpu = timed(packed)
        done = out["X"][:, lay.X_STATUS] == lay.STATUS_ENDED
        simulated = float(out["X"][done, lay.X_T].sum())
        steps = float(out["X"][done, lay.X_STEPS].sum())
        n = simulated / wall
        print(
            f"step {h:4.2f} s: {int(done.sum())} scenarios, {simulated:.3g} scenario-s in "
            f"{wall:.2f} s wall ({cpu:.2f} s CPU; setup {setup:.1f} s): {n:.3g} scenario-s per "
            f"wall-s, {steps / cpu * 1e-6:.2f} M steps per CPU-s ({cpu / steps * 1e9:.0f} ns CPU "
            f"a step; load average {os.getloadavg()[0]:.1f})"
        )
        f = figures(out)
        if base is None:
            base, modes[h] = f, n
            continue
        temp = max(
            float(np.max(np.abs(f[k] - base[k]))) for k in ("peak_front", "peak_rear", "max_diff")
        )
        energy = max(float(np.max(np.abs(f[k] / base[k] - 1.0))) for k in ("recovered", "drawn"))
        ok = temp <= TEMPERATURE_TOL_K and energy <= ENERGY_TOL
        print(
            f"    against 0.5 s: {temp:.3f} K, {100 * energy:.3f} % of energy: "
            f"{'agrees' if ok else 'does not agree'} (within {TEMPERATURE_TOL_K} K, "
            f"{100 * ENERGY_TOL:g} %)"
        )
        if ok:
            modes[h] = n
    if args.scaling:
        scaling(mission)
    best = max(modes, key=lambda k: modes[k])
    print(f"fastest agreeing mode: step {best} s")
    print(f"simulated scenario-seconds per wall-second: {modes[best]:.0f}")
    return 0


def scaling(mission) -> None:
    """Item 5: wall time against scenario count and mission length; memory per scenario."""
    from linewalk.core.line.generate import random_spans
    from linewalk.core.mission import generated_mission
    from linewalk.core.params import presets

    print("cost against the number of scenarios (paper, reference mission, 0.5 s):")
    for n in (125, 250, 500, 1000):
        packed, _ = pack(scenarios(mission, n, 0.5))
        out, wall, cpu = timed(packed)
        steps = float(out["X"][:, lay.X_STEPS].sum())
        print(
            f"  {n:5d} scenarios: {wall:6.2f} s wall, {cpu:6.2f} s CPU, {cpu / steps * 1e9:.0f} ns CPU per step"
        )
    print("cost against the mission's length (generated lines, paper, 100 scenarios, 0.5 s):")
    robot = presets.load("robot", "default")
    rng = np.random.default_rng(5)
    spans = random_spans(rng, 40, 12.0)
    for count in (5, 10, 20, 40):
        m = generated_mission(
            spans[:count], robot, 30.0, "paper", f"{count} spans", line_model="unloaded"
        )
        items = [(i, Scenario(m, "paper", ambient_c=20.0 + 0.1 * i)) for i in range(100)]
        packed, others = pack(items)
        out, wall, cpu = timed(packed)
        steps = float(out["X"][:, lay.X_STEPS].sum())
        length = m.line.total_arc_length_m
        print(
            f"  {count:3d} spans, {length / 1000:5.1f} km, {len(items) - len(others)} run: "
            f"{wall:6.2f} s wall, {cpu:6.2f} s CPU, {cpu / steps * 1e9:.0f} ns CPU per step, "
            f"{steps / len(items):.0f} steps a scenario"
        )
    packed, _ = pack(scenarios(mission, 100, 0.5))
    n = packed.P.shape[0]
    out = run_packed(packed)
    own = (
        packed.P.nbytes + packed.X.nbytes + packed.envs.nbytes + out["S"].nbytes + out["EV"].nbytes
    )
    shared = packed.lines.nbytes + packed.noises.nbytes
    print(
        f"memory per scenario (traces off): {own / n / 1024:.1f} KiB of its own (parameters, "
        f"state, envelope of {packed.envs.shape[1]} segments, per-span books, event buffer) "
        f"+ {shared / 1024:.0f} KiB shared per line and noise stream; bounded by the line and "
        f"envelope size, not by the mission's duration (traces on: "
        f"{(int(packed.P[:, lay.P_BUDGET].max()) + 1) * 11 * 8 / 1024:.0f} KiB more)"
    )


if __name__ == "__main__":
    sys.exit(main())
