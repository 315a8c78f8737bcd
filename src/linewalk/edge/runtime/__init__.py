"""The robot runtime: the closed loop in real time against a hardware layer."""
