"""What to run: the scenario definition, the catalogs of named parts, the registry of controller types and
the sections the loop reads (``run_sections``). May import sensing, plants, trajectories, disturbances,
checks, params, resources and controllers; never the composition root, the loop, outputs, sweep or the interfaces."""
