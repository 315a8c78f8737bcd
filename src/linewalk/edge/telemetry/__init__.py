"""Telemetry at the edge: topics, payload schema, the robot's outbox and the MQTT transport.

The core (models, controllers, simulator) never imports this package.
"""
