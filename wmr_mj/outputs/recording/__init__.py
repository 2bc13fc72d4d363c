"""The Rerun recording of a run: its dashboard (``blueprint``), writing it (``writer``), reading it back
(``reader``). May import ``wmr_mj.run`` and everything below it, and ``wmr_mj.outputs.atomic``."""
