"""Planning before departure: the check (what a mission needs that unpowered braking alone does
not give, and a twin run for thermal stops and energy) and the start window over a forecast day."""
