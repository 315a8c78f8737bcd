"""The running layer: the simulated plant, the mission simulator (the digital twin), the batch
engine, sweeps, planning before departure and calibration. It imports the core and the control
layer, never the edge (docs/architecture.md)."""
