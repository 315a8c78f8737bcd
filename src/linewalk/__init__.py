"""linewalk: digital twin and thermal-aware braking control for ground-wire inspection robots.

The Python API, as the command line has it::

    import linewalk as lw

    mission = lw.load_mission("examples/reference-114-119.toml")
    run = lw.simulate(mission, strategy="paper")          # linewalk simulate
    trace = run.to_dataframe()                            # pandas, the demo extra
    runs = lw.compare(mission, ["baseline", "paper"])     # linewalk compare
    check = lw.check(mission)                             # linewalk check
    plan = lw.plan(mission)                               # linewalk plan
    sweep = lw.sweep("examples/network-sweep.toml", "out/sweep")  # linewalk sweep

Each name is imported on first use (PEP 562), so that ``import linewalk`` stays light and the
robot runtime (``linewalk.edge.runtime``) does not load what it does not run.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from linewalk.core.version import VERSION as __version__

if TYPE_CHECKING:
    from linewalk.core.mission import load_mission as load_mission
    from linewalk.running.planning.check import check_mission as check
    from linewalk.running.planning.plan import plan_mission as plan
    from linewalk.running.sim.compare import compare as compare
    from linewalk.running.sim.simulator import simulate as simulate
    from linewalk.running.sweep.cluster import run_sweep as sweep

# the API's names → (module, name there), imported on first use
_API: dict[str, tuple[str, str]] = {
    "load_mission": ("linewalk.core.mission", "load_mission"),
    "simulate": ("linewalk.running.sim.simulator", "simulate"),
    "compare": ("linewalk.running.sim.compare", "compare"),
    "check": ("linewalk.running.planning.check", "check_mission"),
    "plan": ("linewalk.running.planning.plan", "plan_mission"),
    "sweep": ("linewalk.running.sweep.cluster", "run_sweep"),
}

__all__ = [  # the names of _API, and the version
    "__version__",
    "check",
    "compare",
    "load_mission",
    "plan",
    "simulate",
    "sweep",
]


def __getattr__(name: str) -> Any:
    if name not in _API:
        raise AttributeError(f"module 'linewalk' has no attribute {name!r}")
    module, attribute = _API[name]
    value = getattr(importlib.import_module(module), attribute)
    globals()[name] = value  # the next look-up finds it without coming here
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
