"""The simulated robot on the wire: the plant side of the step interface."""
