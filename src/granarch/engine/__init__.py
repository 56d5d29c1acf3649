"""Engine layer (above supports): parameters, contact law, time loop, Simulation."""
