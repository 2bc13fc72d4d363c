"""Many runs: a sweep file expanded into cells (``sweep``), run by a pool or Dask (``executors``, ``cell``),
resumed and written as results.csv and maps (``sweep_job``, ``maps``). May import outputs, run and
everything below them; never the interfaces (cli, gym)."""
