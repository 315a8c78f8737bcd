"""The mission simulator (the digital twin): the closed loop on the simulated plant, its record,
events and results."""
