"""The composition root: a resolved Scenario turned into its plants, controller, trajectory, disturbance
and sensing wrappers (``build``). May import scenario, sensing, plants, trajectories, disturbances,
checks, params and controllers; never the loop, the outputs, the sweep or the interfaces."""
