"""Safety on lines nobody designed: generated (line, robot, ambient, strategy) cases, every
invariant of :mod:`linewalk.running.planning.verify` checked on each.

    python benchmarks/safety_fuzz.py [--cases 500] [--workers 2] [--max-spans 30] [--seed 0]
                                     [--strategies servo,baseline,paper,optimal,offline-optimum]
                                     [--max-slope-deg 35] [--weather] [--keep DIR]

Case i draws its line, robot and ambient from seed ``seed + i`` (linewalk.core.line.generate:
2-30 spans of 100-1,200 m, c 800-3,000 m, height differences up to ±35 % of the span, tower
slopes up to 35°, robots of 20-80 kg, ambient −20…50 °C) and runs the strategy ``i mod 5``;
with ``--weather`` in a constant ``[weather]`` of its own (wind 0-10 m/s from any direction on
a line of any azimuth, sun 0-1,100 W/m², :func:`linewalk.core.line.generate.random_weather`).
Each case: the simulation, the check before departure on the same run, the invariants.
Prints how the cases ended, one line per invariant with the number of cases that break it,
the wall time, and last ``violations: K of N cases``. ``--keep DIR`` writes every failing case
as a mission that ``linewalk simulate`` runs again (the regression ledgers of tests/data come
from there).
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from linewalk.core.line import generate as gen
from linewalk.core.mission import generated_mission
from linewalk.core.params.mission import STRATEGIES
from linewalk.running.planning.check import check_mission
from linewalk.running.planning.verify import INVARIANTS, violations
from linewalk.running.sim.simulator import simulate


def case_weather(seed: int, ambient_c: float, weather: bool) -> dict[str, float] | None:
    """Case ``seed``'s constant weather (its own stream beside the line's), or None."""
    if not weather:
        return None
    return gen.random_weather(np.random.default_rng((seed, 1)), ambient_c)


def run_case(job: tuple[int, str, int, float, bool]) -> dict:
    seed, strategy, max_spans, max_slope, with_weather = job
    spans, robot, ambient = gen.random_case(seed, max_spans, max_slope)
    weather = case_weather(seed, ambient, with_weather)
    mission = generated_mission(
        spans, robot, ambient, strategy, f"fuzz seed {seed}", weather=weather
    )
    start = time.perf_counter()
    out = {
        "seed": seed,
        "strategy": strategy,
        "spans": len(spans),
        "mass_kg": robot.mass_kg,
        "ambient_c": ambient,
        "found": [],
        "error": "",
    }
    try:
        result = simulate(mission, strategy)
        check = check_mission(mission, strategy=strategy, run=result)
        out["found"] = [(v.invariant, v.detail) for v in violations(mission, result, check)]
        out["end"] = result.end
        out["simulated_s"] = float(result.signals["time_s"][-1])
        out["distance_m"] = float(result.signals["position_m"][-1])
    except Exception as error:  # a crash is a finding too, with its traceback
        out["error"] = f"{error!r}\n{traceback.format_exc()}"
        out["end"] = "crash"
    out["wall_s"] = time.perf_counter() - start
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=500)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--max-spans", type=int, default=gen.SPAN_COUNT_RANGE[1])
    parser.add_argument(
        "--max-slope-deg",
        type=float,
        default=gen.MAX_TOWER_SLOPE_DEG,
        help="bound the wire's slope at the towers tighter (a gentler cohort "
        "whose robots mostly get far)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--strategies", default=",".join(STRATEGIES))
    parser.add_argument("--weather", action="store_true", help="each case in wind and sun")
    parser.add_argument("--keep", type=Path, default=None)
    args = parser.parse_args(argv)
    strategies = args.strategies.split(",")
    jobs = [
        (
            args.seed + i,
            strategies[i % len(strategies)],
            args.max_spans,
            args.max_slope_deg,
            args.weather,
        )
        for i in range(args.cases)
    ]
    start = time.perf_counter()
    with multiprocessing.Pool(args.workers) as pool:
        results = []
        for k, r in enumerate(pool.imap_unordered(run_case, jobs), 1):
            results.append(r)
            if r["found"] or r["error"]:
                more = f" (and {len(r['found']) - 2} more)" if len(r["found"]) > 2 else ""
                print(
                    f"case seed {r['seed']} {r['strategy']}: "
                    + "; ".join(f"{i}: {d}" for i, d in r["found"][:2])
                    + more
                    + r["error"][-600:],
                    flush=True,
                )
            if k % 50 == 0:
                print(f"  {k}/{len(jobs)} cases, {time.perf_counter() - start:.0f} s", flush=True)
    wall = time.perf_counter() - start
    ends = collections.Counter(r["end"] for r in results)
    print("ended: " + ", ".join(f"{k} {v}" for k, v in ends.most_common()))
    print(
        f"simulated {sum(r.get('simulated_s', 0.0) for r in results) / 3600:.0f} h over "
        f"{sum(r.get('distance_m', 0.0) for r in results) / 1000:.0f} km of line; "
        f"slowest case {max(r['wall_s'] for r in results):.1f} s"
    )
    for invariant in INVARIANTS:
        count = sum(1 for r in results if any(i == invariant for i, _ in r["found"]))
        print(f"{invariant}: {count} of {len(results)} cases")
    crashed = sum(1 for r in results if r["error"])
    print(f"crashes: {crashed} of {len(results)} cases")
    print(f"wall time: {wall:.0f} s on {args.workers} workers")
    bad = [r for r in results if r["found"] or r["error"]]
    if args.keep is not None:
        for r in bad:
            spans, robot, ambient = gen.random_case(r["seed"], args.max_spans, args.max_slope_deg)
            note = (
                f"safety_fuzz seed {r['seed']} {r['strategy']}: "
                + "; ".join(f"{i}: {d}" for i, d in r["found"])[:300]
            )
            gen.write_case(
                args.keep,
                f"seed-{r['seed']}",
                spans,
                robot,
                ambient,
                r["strategy"],
                note,
                weather=case_weather(r["seed"], ambient, args.weather),
            )
    print(f"violations: {len(bad)} of {len(results)} cases")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
