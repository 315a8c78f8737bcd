"""Many scenarios at once: the batch engine (issue 12).

The interface (what a sweep calls)::

    from linewalk.running.batch import Scenario, run_batch

    mission = load_mission("examples/reference-114-119.toml")
    scenarios = [
        Scenario(mission, strategy="paper", ambient_c=t, robot={"mass_kg": m}, name=f"{t}-{m}")
        for t in (20.0, 38.0) for m in (35.0, 45.0)
    ]
    for r in run_batch(scenarios):          # list[BatchResult], in the scenarios' order
        r.summary["max_abs_winding_temperature_difference_k"], r.spans[0], r.engine, r.error

A :class:`Scenario` is :func:`linewalk.running.sim.simulator.simulate`'s inputs (mission, strategy,
ambient, step) plus design overrides merged into the mission's robot, motor and gearhead
records (validated as presets are) and a bound (the paper strategy's ΔT_max, the optimal
strategy's bound). A :class:`BatchResult` carries the summary (peak temperatures, largest
|ΔT|, energy to the battery, thermal-stop count and time, mission time, how it ended, the
events with their step, kind and position), one row per span, which engine ran it and why,
and the error if the scenario failed (a failed scenario is a result, never an exception).

Scope: both wires (``line_model = "loaded"``, the wire bending under the robot, and
``"unloaded"``, the ledger's catenary) and one constant ambient per scenario; the strategies
servo, baseline and paper with the paper's mapping estimator, the stop-and-cool rule and the
supervisor's envelope (above-rating and powered braking). A run in which the supervisor would
halt (no progress, battery reserve), a line with a stretch beyond the robot, and every other
strategy run on the reference simulator (``engine`` says which ran and ``reference_reason``
why). docs/batch.md has the figures.

Modules: :mod:`.scenario` (the records), :mod:`.run` (run_batch), :mod:`.engine` (the
compiled kernel and its results), :mod:`.pack` (scenarios into the kernel's arrays, which
ones it covers), :mod:`.generate` (the kernel's source from the models'), :mod:`.layout`
(the arrays' columns), ``kernel_*`` and :mod:`.line_kernel` (the loop as plain Python over
arrays), :mod:`.summary` (a reference run's summary and span rows).
"""

from linewalk.running.batch.reference import run_reference
from linewalk.running.batch.run import ENGINES, run_batch
from linewalk.running.batch.scenario import BatchResult, Scenario, scenario_mission

__all__ = ["ENGINES", "BatchResult", "Scenario", "run_batch", "run_reference", "scenario_mission"]
