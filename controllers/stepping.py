"""The argument checks shared by the objects a caller steps (the learner and the observer).

Both follow one protocol: the first ``update`` after ``reset`` only records the state; each later
call gets the state at the end of the step, the input held over it and its length h. ``update``
checks these and hands them to the unchecked ``advance`` that per-step loops call directly.

``dot`` is ``numpy.dot`` for those per-step paths.
"""

from __future__ import annotations

import numpy as np

# numpy.dot's own C function, without the __array_function__ dispatch in front of it (NEP 18's
# ``_implementation``): the same products to the bit, ~0.25 us less per call on the small arrays
# of a control step (0.44 us against 0.69 us for a 2x10 matrix times a vector).
dot = getattr(np.dot, "_implementation", np.dot)


def checked_step(x, u_applied, h, n_states: int, n_inputs: int, started: bool,
                 needs_input: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """``x`` and ``u_applied`` as float arrays of the right shapes; ValueError naming the argument if not.

    ``u_applied`` and ``h`` are checked only once the record has started (``started``), and
    ``u_applied`` only where the stepped object uses it (``needs_input``).
    """
    x = np.asarray(x, dtype=float)
    if x.shape != (n_states,):
        raise ValueError(f"x: expected shape ({n_states},), got {x.shape}")
    if started:
        if h is None or not h > 0:
            raise ValueError(f"h: expected a step > 0 [s], got {h}")
        if needs_input:
            u_applied = np.asarray(u_applied, dtype=float)
            if u_applied.shape != (n_inputs,):
                raise ValueError(f"u_applied: expected shape ({n_inputs},), got {u_applied.shape}")
    return x, u_applied
