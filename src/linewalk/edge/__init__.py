"""The edge layer: files and plots (io), telemetry, the ground station, the robot runtime and the
command line. Everything that meets the outside world lives here (docs/architecture.md)."""
