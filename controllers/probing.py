"""Seeded probing signals that keep an online learner's regressor persistently exciting.

Without excitation the integral Bellman residual (eqs 27-29) stops carrying information once the
state settles and the critic stalls. A probe n(t) is added to the actor's input; the learner
removes its effect from the residual (see ``controllers.irl``).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.stepping import dot


class MultiSineProbe:
    """Sum of sines with seeded frequencies and phases, one independent set per input channel.

    n_c(t) = amplitude_c * sqrt(2 / n_tones) * sum_j sin(omega_cj t + psi_cj)   for t < stop_time,
    n_c(t) = 0                                                                   afterwards.

    With ``mixing`` (an n_inputs x n_modes matrix) the sums are drawn per mode and the input is
    mixing @ n_modes(t): for a differential drive, mixing = [[1, 1], [1, -1]] gives a common mode
    (both wheels alike: drive) and a differential mode (turn) with their own amplitudes, so that
    the weaker lateral channel can be excited harder than the longitudinal one.

    With distinct frequencies each channel has RMS ``amplitude_c``. The band is cut into
    ``n_tones`` bins of equal log-width; each channel draws one frequency log-uniformly in each
    bin and each tone's phase uniformly in [0, 2 pi), all from ``numpy.random.default_rng(seed)``.

    Parameters
    ----------
    n_inputs : int
        Number of input channels m.
    amplitude : float or array_like, shape (n_inputs,) or (n_modes,)
        RMS of each channel (of each mode, with ``mixing``) while on.
    n_tones : int, default 12
        Tones per channel.
    frequency_band : (float, float), default (0.1, 10.0)
        Lowest and highest angular frequency [rad/s].
    stop_time : float, default inf
        Time [s] from which the probe is zero.
    seed : int, default 0
        Seed of the frequencies and phases; ``reset`` draws them again.
    mixing : array_like, shape (n_inputs, n_modes), optional
        Maps the modes' sums onto the inputs (default: one mode per input, the identity).

    Attributes
    ----------
    frequencies, phases : ndarray, shape (n_modes, n_tones)
    signal : ndarray, shape (n_inputs,)
        The last value returned (a view, overwritten by the next call).
    """

    def __init__(self, n_inputs: int, amplitude, n_tones: int = 12,
                 frequency_band: tuple[float, float] = (0.1, 10.0), stop_time: float = math.inf,
                 seed: int = 0, mixing=None):
        if int(n_inputs) != n_inputs or n_inputs < 1:
            raise ValueError(f"n_inputs: expected an integer >= 1, got {n_inputs}")
        if int(n_tones) != n_tones or n_tones < 1:
            raise ValueError(f"n_tones: expected an integer >= 1, got {n_tones}")
        low, high = (float(v) for v in frequency_band)
        if not 0.0 < low <= high:
            raise ValueError(f"frequency_band: expected 0 < low <= high [rad/s], got {frequency_band}")
        self.mixing = None
        n_modes = int(n_inputs)
        if mixing is not None:
            self.mixing = np.array(mixing, dtype=float)
            if self.mixing.ndim != 2 or self.mixing.shape[0] != n_inputs or not np.all(np.isfinite(self.mixing)):
                raise ValueError(f"mixing: expected a finite ({n_inputs}, n_modes) matrix, got shape {self.mixing.shape}")
            n_modes = self.mixing.shape[1]
        try:
            amplitude = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_modes,)).copy()
        except ValueError:
            raise ValueError(f"amplitude: expected a scalar or {n_modes} values, got {amplitude!r}") from None
        if np.any(amplitude < 0) or not np.all(np.isfinite(amplitude)):
            raise ValueError(f"amplitude: expected finite values >= 0, got {amplitude}")
        if not stop_time >= 0.0:
            raise ValueError(f"stop_time: expected >= 0 [s], got {stop_time}")
        self.n_inputs, self.n_modes, self.n_tones = int(n_inputs), n_modes, int(n_tones)
        self.frequency_band = (low, high)
        self.stop_time = float(stop_time)
        self._scaled_amplitude = amplitude * math.sqrt(2.0 / self.n_tones)
        self.signal = np.zeros(self.n_inputs)
        # input c = sum over modes and tones of mixing[c, mode] * amplitude[mode] * sin(angle): one product
        mixing_matrix = np.eye(self.n_inputs) if self.mixing is None else self.mixing
        self._tone_gains = np.repeat(mixing_matrix * self._scaled_amplitude, self.n_tones, axis=1)
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """Draw the frequencies and phases from ``seed``."""
        rng = np.random.default_rng(seed)
        # stratified: one tone drawn log-uniformly in each of n_tones equal log-width bins, so that
        # no seed leaves a part of the band empty
        edges = np.linspace(*np.log(self.frequency_band), self.n_tones + 1)
        self.frequencies = np.exp(rng.uniform(edges[:-1], edges[1:], (self.n_modes, self.n_tones)))
        self.phases = rng.uniform(0.0, 2.0 * np.pi, (self.n_modes, self.n_tones))
        self.signal.fill(0.0)
        self.tones = TonePhasors(self.frequencies.reshape(-1), self.phases.reshape(-1))

    def __call__(self, t: float) -> np.ndarray:
        """The probe at time ``t`` [s], shape (n_inputs,), written into ``signal`` (``TonePhasors``)."""
        if t >= self.stop_time:
            self.signal.fill(0.0)
            return self.signal
        dot(self._tone_gains, self.tones.sines(t), out=self.signal)
        return self.signal


_REANCHOR = 1000   # the phase error of 1000 turns stays below 1e-13 rad


class TonePhasors:
    """sin(omega t + psi) of many tones at once, for calls at a steady rate.

    Called at times a constant step apart (a control loop), each tone's phasor is turned by that
    step, one complex product for all tones instead of a sine each; any other time, and every
    ``_REANCHOR`` calls against the round-off of the turns, evaluates the phases anew.

    Parameters
    ----------
    rates, offsets : ndarray of equal shape
        omega [rad/s] and psi [rad] of each tone (any shape: a batch of probes is one (N, tones) set).
    """

    def __init__(self, rates: np.ndarray, offsets: np.ndarray):
        self.rates, self.offsets = rates, offsets
        self._last_time = self._step = math.nan
        self._turns = 0

    def sines(self, t: float) -> np.ndarray:
        """sin(rates t + offsets), the imaginary part of the phasors (a view, renewed at each anchor)."""
        step = t - self._last_time
        if abs(step - self._step) <= 1e-9 * self._step and self._turns < _REANCHOR:
            self._phasors *= self._turn
            self._turns += 1
        else:
            self._phasors = np.exp(1j * (self.rates * t + self.offsets))
            self._sines = self._phasors.imag   # a view, made once per anchor
            self._turns = 0
            if step > 0.0:
                self._step = step
                self._turn = np.exp(1j * self.rates * step)
        self._last_time = t
        return self._sines
