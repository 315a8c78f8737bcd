"""Simulation speed: simulated seconds per wall-clock second for the reference mission.

Runs every strategy several times at the mission's default step (the one the convergence test
shows accurate) on one core and prints the median ratio for each: the reference simulator
(``simulate()``), then the batch engine (issue 12, :mod:`linewalk.running.batch`) with one scenario
for the paper's strategies (servo, baseline, paper), whose runs agree with the reference's
bit for bit. The engine's figure is the compiled run itself; its setup (the supervisor's
envelope, built once per design and ambient and shared by every strategy of a sweep) is
printed beside it. The target (at least 10^5x real time) is set for servo, baseline and
paper: the last line is the smallest of those, each on its faster engine. The look-ahead
strategies (optimal, and offline-optimum whose timing includes its whole-mission CasADi
solve) are printed too, on their own line.

With ``--loaded`` (issue 15) each run is paired with one on the other line model (the wire
bending under the robot, ``line_model = "loaded"``, against the mission's own, the reference
example's "unloaded"), interleaved so that a change of the machine's load hits both alike, and
the slowdown the loaded span costs (median of the pairs' ratios of CPU time per simulated
second; target ≤ 10 %) is
printed per strategy; the loaded line's one-off table build is printed separately (it is made
once per mission load, and cached for the same spans, robot and wire).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from typing import Any

from linewalk.core.mission import Mission, load_mission, mission_from_dict
from linewalk.core.params import presets
from linewalk.core.params.mission import STRATEGIES
from linewalk.running.sim.simulator import simulate

ROOT = Path(__file__).resolve().parents[1]
PAPER_STRATEGIES = ("servo", "baseline", "paper")


def other_line_model(path: Path, mission: Mission) -> Mission:
    data = presets.read_toml(path)
    data["line_model"] = "loaded" if mission.config.line_model == "unloaded" else "unloaded"
    return mission_from_dict(data, path.parent, str(path))


def timed(mission: Mission, strategy: str) -> tuple[float, float, float]:
    """(wall time [s], this process's CPU time [s], simulated time [s]) of one run."""
    start, cpu = time.perf_counter(), time.process_time()
    result = simulate(mission, strategy)
    return (
        time.perf_counter() - start,
        time.process_time() - cpu,
        float(result.signals["time_s"][-1]),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--mission", default=str(ROOT / "examples" / "reference-114-119.toml"))
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--strategies", default=",".join(STRATEGIES), help="comma-separated (default: all)"
    )
    parser.add_argument(
        "--loaded", action="store_true", help="also time the other line model, interleaved"
    )
    args = parser.parse_args(argv)
    path = Path(args.mission)
    mission = load_mission(path)
    other = None
    if args.loaded:
        start = time.perf_counter()
        other = other_line_model(path, mission)
        print(
            f"{other.config.line_model} line built in {time.perf_counter() - start:.2f} s "
            f"(once per mission load)"
        )
    step = mission.config.simulation.step_s
    print(
        f"mission {mission.config.name!r} ({mission.config.line_model}), step {step} s, "
        f"{args.repeats} runs per strategy"
    )
    ratios = {}
    slowdowns = {}
    for strategy in [s for s in args.strategies.split(",") if s]:
        simulate(mission, strategy)  # warm-up (imports, caches)
        if other is not None:
            simulate(other, strategy)
        walls, pairs, simulated = [], [], 0.0
        for _ in range(args.repeats):
            wall, cpu, simulated = timed(mission, strategy)
            walls.append(wall)
            if other is not None:
                _, other_cpu, other_simulated = timed(other, strategy)
                # CPU time per simulated second: the loaded run's mission time differs a little,
                # and CPU time is less disturbed than wall time by the machine's other jobs
                pairs.append((other_cpu / other_simulated) / (cpu / simulated))
        wall = statistics.median(walls)
        ratios[strategy] = simulated / wall
        print(
            f"{strategy:15s} simulated {simulated:8.1f} s  median wall {wall:6.3f} s  "
            f"{ratios[strategy]:8.0f}x real time"
        )
        if pairs:
            slowdowns[strategy] = statistics.median(pairs) - 1.0
            print(
                f"{'':15s} {other.config.line_model if other else ''} line: CPU time per "
                f"simulated second {100.0 * slowdowns[strategy]:+.1f} % (median of {len(pairs)} pairs, "
                f"{100.0 * (min(pairs) - 1.0):+.1f} to {100.0 * (max(pairs) - 1.0):+.1f} %)"
            )
    if slowdowns:
        worst = max(slowdowns, key=lambda k: slowdowns[k])
        print(
            f"largest slowdown from the line model: {100.0 * slowdowns[worst]:+.1f} % ({worst}; "
            f"target ≤ +10 %)"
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
        from linewalk.running.batch import Scenario
        from linewalk.running.batch import layout as lay
        from linewalk.running.batch.engine import kernel, run_packed
        from linewalk.running.batch.pack import pack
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
