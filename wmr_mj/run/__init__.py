"""Running: the simulation loop, one scenario over its plants, the Result and its metrics."""
