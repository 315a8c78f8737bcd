"""The ground station: store, acknowledge, command and show the robots' telemetry."""
