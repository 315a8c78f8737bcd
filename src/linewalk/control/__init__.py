"""The control layer: estimation, the strategies, the optimal allocator, the safety supervisor,
their assembly from a mission and the closed loop. Runs unchanged on the robot and in the twin;
it sees only sensor readings and imports only the core (docs/architecture.md)."""
