"""Who drives while a learner learns: a behaviour policy until the learned one has converged.

Off-policy learning (``controllers.least_squares``) evaluates and improves the learner's target
policy from whatever input is applied, so a stabilising behaviour policy can drive the plant while
the learner learns, and the target policy takes over once it has settled (the structure of Jiang &
Jiang 2012's off-policy learning with a Simplex-style switch: Seto, Krogh, Sha et al. 1998). The
supervisor here decides the switch from what the learner reports once per window and from a
tracking error it reads every step:

* hand over (behaviour -> learned) when the last ``windows`` evaluations were all accepted, the actor
  weights moved by less than ``actor_tolerance`` of their norm over them, the actor's P(W2) is
  positive definite, and the tracking error stayed below ``handover_error`` throughout;
* fall back (learned -> fallback, the behaviour policy again) when the error exceeds
  ``fallback_error``; from there it hands over again under the same conditions, counted afresh.

Defaults, measured on the WMR from the paper's pose (docs/wmr_controllers.md, "Learning from the
paper's pose"): 10 windows of 0.2 s, 2%, 5 cm, 0.3 m. Without the error condition one seed handed over in the
middle of a start-up excursion at 15 s and ended 96% away from the LQR weights.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Callable

import numpy as np

BEHAVIOUR, LEARNED, FALLBACK = 0, 1, 2
MODES: tuple[str, ...] = ("behaviour", "learned", "fallback")   # the ``mode`` signal's values, in order


class HandOverSupervisor:
    """Switches a learner's applied input between a behaviour policy and its learned policy.

    Parameters
    ----------
    tracking_error : callable x -> float
        The error the bounds apply to, from the learner's state (for the WMR: |e| in metres).
    windows : int, default 10
        N: hand over only after N consecutive accepted evaluations (one per learner window).
    actor_tolerance : float, default 0.02
        Largest relative change |W2(now) - W2(N windows ago)| / |W2(now)| at hand-over.
    handover_error : float, default 0.05
        The tracking error must have stayed below this over those N windows.
    fallback_error : float, default 0.3
        After hand-over, an error above this gives control back to the behaviour policy.

    Attributes
    ----------
    mode : int
        ``BEHAVIOUR``, ``LEARNED`` or ``FALLBACK`` (names in ``MODES``).
    handover_time : float
        Time of the first hand-over [s] (NaN before).
    fallback_count : int
        Fall-backs since ``reset``.
    """

    def __init__(self, tracking_error: Callable[[np.ndarray], float], windows: int = 10,
                 actor_tolerance: float = 0.02, handover_error: float = 0.05, fallback_error: float = 0.3):
        if not callable(tracking_error):
            raise ValueError("tracking_error: expected a callable x -> float")
        if int(windows) != windows or windows < 1:
            raise ValueError(f"windows: expected an integer >= 1, got {windows}")
        if not actor_tolerance > 0:
            raise ValueError(f"actor_tolerance: expected a fraction > 0, got {actor_tolerance}")
        if not 0 < handover_error < fallback_error:
            raise ValueError(f"handover_error, fallback_error: expected 0 < handover_error < fallback_error, "
                             f"got {handover_error}, {fallback_error}")
        self.tracking_error = tracking_error
        self.windows, self.actor_tolerance = int(windows), float(actor_tolerance)
        self.handover_error, self.fallback_error = float(handover_error), float(fallback_error)
        self.reset()

    def reset(self) -> None:
        """Back to the behaviour policy, no history, no hand-over, no fall-back."""
        self.mode = BEHAVIOUR
        self.handover_time = math.nan
        self.fallback_count = 0
        # per closed window: (accepted, largest error in it, actor weights at its end); N + 1 of them
        # so that the newest weights compare with those N windows before
        self._history: deque = deque(maxlen=self.windows + 1)
        self._window_error = 0.0

    @property
    def learned(self) -> bool:
        """Whether the learned policy drives."""
        return self.mode == LEARNED

    def observe(self, x: np.ndarray) -> None:
        """Read the tracking error of this step; fall back if the learned policy let it exceed the bound."""
        error = float(self.tracking_error(x))
        if not error <= self._window_error:   # NaN counts as the largest
            self._window_error = error
        if self.mode == LEARNED and not error <= self.fallback_error:
            self.mode = FALLBACK
            self.fallback_count += 1
            self._history.clear()

    def window_closed(self, time: float, accepted: bool, actor_weights: np.ndarray, positive_definite: bool) -> None:
        """A learner window ended at ``time``: was its evaluation accepted, the actor weights now and
        whether their P is positive definite; hands over if the conditions hold."""
        self._history.append((bool(accepted), self._window_error, np.array(actor_weights, dtype=float)))
        self._window_error = 0.0
        if self.mode == LEARNED or len(self._history) <= self.windows or not positive_definite:
            return
        recent = list(self._history)[1:]
        if not all(ok and error < self.handover_error for ok, error, _ in recent):
            return
        newest, oldest = self._history[-1][2], self._history[0][2]
        if np.linalg.norm(newest - oldest) < self.actor_tolerance * np.linalg.norm(newest):
            self.mode = LEARNED
            if math.isnan(self.handover_time):
                self.handover_time = float(time)
