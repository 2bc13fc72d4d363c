"""wmr-mj: a MuJoCo testbed for the IRL actor-critic + disturbance-observer WMR controller.

Its packages are layered (``[tool.importlinter]`` in pyproject.toml, drawn in docs/development.md):
each imports only the layers below it. This file imports nothing of them."""

import os as _os
import signal as _signal
import sys as _sys

__version__ = "0.1.0"


def _interrupted_on_the_way_in(signum, frame):
    """Ctrl-C or SIGTERM while the command is still importing: a clean exit (wmr_mj.cli replaces this)."""
    _sys.stderr.write("wmr-mj: interrupted before a simulation started; nothing was written\n")
    raise SystemExit(128 + signum)


# Only when this import is the start of the wmr-mj command (the console script, or python -m
# wmr_mj.cli, whose argv[0] is "-m" while its packages are imported), never for a library user.
if _sys.argv and (_sys.argv[0] == "-m" or _os.path.basename(_sys.argv[0]) == "wmr-mj"):
    for _signum in (_signal.SIGINT, _signal.SIGTERM):
        if _signal.getsignal(_signum) in (_signal.default_int_handler, _signal.SIG_DFL):
            _signal.signal(_signum, _interrupted_on_the_way_in)
