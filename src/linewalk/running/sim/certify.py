"""The certified offline optimum (issue 24): the whole-mission NLP's plan replayed in the
plant, and resolved with its ΔT bound tightened where the replay exceeds it, until the replay
holds the bound within :data:`REPLAY_TOLERANCE_K` (at most :data:`MAX_RESOLVES` resolves).

Why the replay differs from the NLP's own trajectory: the NLP steps each segment (up to a grid
length, 10-20 m) with the copper loss held at its start value, while the plant integrates the
exact step every control period; the replay's currents follow the plan per segment while the
demand varies along it; the observer, not the truth, sets the allocation's limits; and at a
tower the supervisor's powered braking starts where its envelope says, not at a segment's
edge. Those errors are local, so the bound is tightened locally: at the two nodes of each
segment on which the replay exceeded it, by the excess (on that side: front hotter or rear
hotter), cumulatively over the resolves. The result carries the replay's max |ΔT|, its energy,
the NLP's own optimum at the untightened bound and the number of resolves
(:meth:`linewalk.control.optimal.offline_result.OfflineResult.certification`).

This module runs no simulation itself: ``replay`` is the simulator's
(:func:`linewalk.running.sim.simulator.simulate`, which certifies the ``offline-optimum``
strategy this way)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from linewalk.control.optimal.offline_result import OfflineResult
    from linewalk.running.sim.result import SimulationResult

#: the replay may exceed the bound by this much [K] (the issue's ≤ bound + 0.02 K)
REPLAY_TOLERANCE_K = 0.02
#: resolves after the first solve, at most
MAX_RESOLVES = 4
#: each tightening aims this far inside the bound [K] (the excess alone would land on it)
TIGHTEN_MARGIN_K = 0.005

Solve = Callable[["tuple[np.ndarray, np.ndarray] | None"], "OfflineResult"]
Replay = Callable[["OfflineResult"], "SimulationResult"]


def segment_excess_k(result: OfflineResult, run: SimulationResult) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of ``result``'s route: how far the replay's T_w1 − T_w2 rose above the bound
    and T_w2 − T_w1 above it, at the most, while the robot was on that segment [K] (≤ 0: held)."""
    s = run.signals
    diff = np.asarray(s["winding_temperature_front_c"] - s["winding_temperature_rear_c"])
    pos = np.asarray(s["position_m"])
    k = np.clip(
        np.searchsorted(result.position_m, pos, side="right") - 1, 0, len(result.position_m) - 1
    )
    upper = np.full(len(result.position_m), -np.inf)
    lower = np.full(len(result.position_m), -np.inf)
    np.maximum.at(upper, k, diff - result.bound_k)
    np.maximum.at(lower, k, -diff - result.bound_k)
    return upper, lower


def tightened_k(
    bounds: tuple[np.ndarray, np.ndarray], excess: tuple[np.ndarray, np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """``bounds`` (per node, each side) lowered at both nodes of every segment whose excess
    on that side is above :data:`REPLAY_TOLERANCE_K`, by the excess and
    :data:`TIGHTEN_MARGIN_K` (not below 0)."""
    out = []
    for bound, over in zip(bounds, excess, strict=True):
        cut = np.where(over > REPLAY_TOLERANCE_K, over + TIGHTEN_MARGIN_K, 0.0)
        node_cut = np.zeros(len(bound))
        node_cut[:-1] = cut
        node_cut[1:] = np.maximum(node_cut[1:], cut)
        out.append(np.maximum(bound - node_cut, 0.0))
    return out[0], out[1]


def certified_offline(solve: Solve, replay: Replay) -> tuple[OfflineResult, SimulationResult]:
    """Solve (``solve(None)``: at the nominal bound), replay, and while the replay's max
    |ΔT| exceeds the bound by more than :data:`REPLAY_TOLERANCE_K`, tighten the bounds where
    it did (:func:`tightened_k`) and resolve (``solve(bounds)``), at most :data:`MAX_RESOLVES`
    times; also stops when a tightening changes nothing or the plan itself does not hold its
    bound (a slack: the channels cannot hold it). A plan that holds a hard limit only by a
    slack (thermal stops the NLP does not plan) is still tightened: its replay comes closer
    (the heavy robot's long descent at 40 °C: 3.03 K untightened, 2.19 K after four resolves)
    but need not hold the bound. The last plan with its replay's figures
    (``replay_certified``: whether the replay holds the bound), and that replay."""
    result = first = solve(None)
    nodes = len(first.position_m) + 1
    bounds = (np.full(nodes, first.bound_k), np.full(nodes, first.bound_k))
    resolves = 0
    first_worst = None
    while True:
        run = replay(result)
        worst = run.summary()["max_abs_winding_temperature_difference_k"]
        first_worst = worst if first_worst is None else first_worst
        done = worst <= result.bound_k + REPLAY_TOLERANCE_K or resolves >= MAX_RESOLVES
        if done or float(np.max(result.bound_slack_k)) > REPLAY_TOLERANCE_K:
            break
        new = tightened_k(bounds, segment_excess_k(result, run))
        if all(np.array_equal(a, b) for a, b in zip(new, bounds, strict=True)):
            break  # the excess lies where no node bound reaches (the first node)
        bounds = new
        result = solve(bounds)
        resolves += 1
    certified = replace(
        result,
        replay_max_abs_dt_k=float(worst),
        replay_energy_wh=float(run.summary()["energy_to_battery_wh"]),
        model_optimum_wh=first.energy_to_battery_wh,
        resolves=resolves,
        nlp_bound_min_k=float(min(bounds[0].min(), bounds[1].min())),
        first_replay_max_abs_dt_k=float(first_worst),
        replay_certified=bool(worst <= result.bound_k + REPLAY_TOLERANCE_K),
    )
    return certified, run
