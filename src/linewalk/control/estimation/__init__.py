"""Winding-temperature estimation on the robot: the paper mapping, the observer (a Kalman
filter per motor), its housing adaptation and the flange-sensor fault monitor."""
