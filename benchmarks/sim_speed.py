"""Simulation speed: simulated seconds per wall-clock second for the reference mission.

Runs every strategy several times at the mission's default step (the one the convergence test
shows accurate) on one core and prints the median ratio for each: the reference simulator
(``simulate()``), then the batch engine (issue 12, :mod:`linewalk.batch`) with one scenario
for the paper's strategies (servo, baseline, paper), whose runs agree with the reference's
bit for bit. The engine's figure is the compiled run itself; its setup (the supervisor's
envelope, built once per design and ambient and shared by every strategy of a sweep) is
printed beside it. The target (at least 10^5x real time) is set for servo, baseline and
paper: the last line is the smallest of those, each on its faster engine. The look-ahead
strategies (optimal, and offline-optimum whose timing includes its whole-mission CasADi
solve) are printed too, on their own line.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from linewalk.mission import STRATEGIES, load_mission
from linewalk.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
PAPER_STRATEGIES = ("servo", "baseline", "paper")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default=str(ROOT / "examples" / "reference-114-119.toml"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--strategies", default=",".join(STRATEGIES), help="comma-separated (default: all)"
    )
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    step = mission.config.simulation.step_s
    print(f"mission {mission.config.name!r}, step {step} s, {args.repeats} runs per strategy")
    ratios = {}
    chosen = [s for s in args.strategies.split(",") if s]
    for strategy in chosen:
        simulate(mission, strategy)  # warm-up (imports, caches)
        walls, simulated = [], 0.0
        for _ in range(args.repeats):
            start = time.perf_counter()
            result = simulate(mission, strategy)
            walls.append(time.perf_counter() - start)
            simulated = float(result.signals["time_s"][-1])
        wall = statistics.median(walls)
        ratios[strategy] = simulated / wall
        print(
            f"{strategy:15s} simulated {simulated:8.1f} s  median wall {wall:6.3f} s  "
            f"{ratios[strategy]:8.0f}x real time"
        )
    lookahead = {k: v for k, v in ratios.items() if k not in PAPER_STRATEGIES}
    if lookahead:
        slowest = min(lookahead, key=lambda k: lookahead[k])
        print(f"look-ahead strategies (issue 4), smallest: {lookahead[slowest]:.0f}x ({slowest})")
    paper = {k: v for k, v in ratios.items() if k in PAPER_STRATEGIES}
    engine = engine_ratios(mission, args.repeats)
    best = {k: max(paper.get(k, 0.0), engine.get(k, 0.0)) for k in PAPER_STRATEGIES}
    smallest = min(best, key=lambda k: best[k])
    where = "batch engine" if engine.get(smallest, 0.0) >= paper.get(smallest, 0.0) else "reference"
    print(
        f"smallest real-time ratio (servo, baseline, paper): {best[smallest]:.0f}x "
        f"({smallest}, {where})"
    )
    return 0


def engine_ratios(mission: Any, repeats: int) -> dict[str, float]:
    """The batch engine with one scenario per strategy: median real-time ratio of its run."""
    try:
        from linewalk.batch import Scenario
        from linewalk.batch import layout as lay
        from linewalk.batch.engine import kernel, run_packed
        from linewalk.batch.pack import pack
    except ImportError as error:  # numba not installed
        print(f"batch engine: not available ({error})")
        return {}
    start = time.perf_counter()
    kernel()
    print(
        f"batch engine: compiled or loaded from numba's cache in {time.perf_counter() - start:.1f} s"
    )
    ratios = {}
    for strategy in PAPER_STRATEGIES:
        start = time.perf_counter()
        packed, others = pack([(0, Scenario(mission, strategy))])
        setup = time.perf_counter() - start
        if others:
            print(f"{strategy:15s} batch engine: not covered ({others[0][2]})")
            continue
        run_packed(packed)  # warm-up
        walls = []
        for _ in range(repeats):
            start = time.perf_counter()
            out = run_packed(packed)
            walls.append(time.perf_counter() - start)
        simulated = float(out["X"][0, lay.X_T])
        wall = statistics.median(walls)
        ratios[strategy] = simulated / wall
        print(
            f"{strategy:15s} batch engine, one scenario: median wall {wall * 1e3:6.1f} ms "
            f"{ratios[strategy]:8.0f}x real time (setup {setup * 1e3:.0f} ms: envelope, "
            f"arrays; with it {simulated / (wall + setup):.0f}x)"
        )
    return ratios


if __name__ == "__main__":
    sys.exit(main())
