"""The wire bending under the robot: loaded spans (elastic catenary with the robot's wheel
loads), their per-span tables (`LoadedLine`) and the discretised chain that checks them.

`elastic` holds the physics as pure functions; `LoadedLine` binds a `LineSection`, the robot's
mass and wheelbase and a wire preset (`presets.load("wire", "gs-7x3.15")`); `chain` is the
independent check used by the tests and `benchmarks/loaded_span.py`.
"""

from linewalk.core.line.loaded import elastic
from linewalk.core.line.loaded.line import TABLE_TOLERANCES, LoadedLine, RobotOnWire, WheelContact

__all__ = ["TABLE_TOLERANCES", "LoadedLine", "RobotOnWire", "WheelContact", "elastic"]
