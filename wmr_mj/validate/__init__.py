"""The verdict on the paper: each of its claims beside the evidence of both plants (``wmr-mj validate``).

``claims`` is the catalogue (the claims, quoted with their section or equation, the runs and metrics
that test them, the thresholds, and how a verdict follows from the measured values); ``evidence`` runs
what the catalogue names and measures the metrics; ``page`` writes ``claims.json``, the figures
(Figs. 3, 5, 6 of the paper) and ``index.html``. Above ``wmr_mj.sweep`` and below the CLI: it may
import ``wmr_mj.run``, ``wmr_mj.outputs``, ``wmr_mj.scenario``, ``wmr_mj.audit`` and what they stand on.
"""
