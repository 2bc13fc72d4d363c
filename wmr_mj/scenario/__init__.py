"""What to run: the typed schema reader, the scenario definition, the catalogs of named parts, and
the build step that turns a scenario into plants, a trajectory and a controller."""
