"""The core layer: units, the vocabulary and the step interface, parameter records and presets,
the physics (models), the line, the weather, the drivetrain and the mission. It imports nothing
above it (docs/architecture.md)."""
