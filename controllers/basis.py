"""Value-function bases phi(x) with their gradients, for the critic V(x) = W^T phi(x) (eq 26).

Two kinds:

* ``QuadraticBasis``: products x_i x_j over a chosen set of pairs (all of them by default). Its
  weights map one-to-one onto a symmetric matrix P with V = x^T P x, so a learned critic can be
  compared with the solution of a Riccati equation. ``paper_basis()`` is the paper's 9-term case
  for its 4-state error system (section 4.1: W1(0) = ones(9, 1)).
* ``PolynomialBasis``: any monomials prod_i x_i^e_i given by an exponent table, e.g. all terms of
  degrees 2 and 4, for value functions that are not quadratic.

Both fill caller-owned or internal preallocated arrays: one evaluation per control step is the
use they are built for.
"""

from __future__ import annotations

from itertools import combinations_with_replacement, product
from typing import Iterable, Sequence

import numpy as np

from controllers.stepping import dot


def _state_names(n_states: int, state_names: Sequence[str] | None) -> tuple[str, ...]:
    if state_names is None:
        return tuple(f"x{i}" for i in range(n_states))
    names = tuple(str(s) for s in state_names)
    if len(names) != n_states:
        raise ValueError(f"state_names: expected {n_states} names, got {len(names)}")
    return names


class PolynomialBasis:
    """Monomial basis phi_k(x) = prod_i x_i ** exponents[k, i].

    Parameters
    ----------
    exponents : array_like of int, shape (n_terms, n_states)
        Non-negative exponents, one row per term; rows must be distinct and none all-zero
        (a constant term has no gradient and cannot be learned by (29)).
    state_names : sequence of str, optional
        Names of the states used in ``labels`` (default ``x0, x1, ...``).

    Attributes
    ----------
    n_states, n_terms : int
    exponents : ndarray of int, shape (n_terms, n_states)
    labels : tuple of str
        One readable name per term, e.g. ``"x0^2*x1"``.

    Examples
    --------
    >>> basis = PolynomialBasis.of_degrees(2, (2, 4))
    >>> basis.n_terms
    8
    """

    def __init__(self, exponents: np.ndarray, state_names: Sequence[str] | None = None):
        table = np.asarray(exponents)
        if table.ndim != 2 or table.shape[0] == 0 or table.shape[1] == 0:
            raise ValueError(f"exponents: expected a non-empty 2-D table (terms x states), got shape {table.shape}")
        if not np.issubdtype(table.dtype, np.integer) or np.any(table < 0):
            raise ValueError("exponents: expected non-negative integers")
        if np.any(table.sum(axis=1) == 0):
            raise ValueError("exponents: a constant term (all exponents zero) has no gradient")
        if len({tuple(row) for row in table.tolist()}) != table.shape[0]:
            raise ValueError("exponents: rows must be distinct")
        self.exponents = table.astype(np.int64)
        self.n_terms, self.n_states = self.exponents.shape
        self.state_names = _state_names(self.n_states, state_names)
        self.labels = tuple(self._label(row) for row in self.exponents)
        # d phi_k / d x_i = e_ki * prod_j x_j ** (e_kj - [j == i]); rows with e_ki = 0 get
        # coefficient 0, so their lowered exponent is clipped at 0 instead of going negative.
        eye = np.eye(self.n_states, dtype=np.int64)
        self._lowered = np.maximum(self.exponents[None, :, :] - eye[:, None, :], 0)  # (n, K, n)
        self._coefficient = self.exponents.T.astype(float)  # (n, K)
        self._phi = np.empty(self.n_terms)
        self._grad = np.empty((self.n_terms, self.n_states))

    @classmethod
    def of_degrees(cls, n_states: int, degrees: Iterable[int], state_names: Sequence[str] | None = None):
        """All monomials of the given total degrees in ``n_states`` variables.

        Parameters
        ----------
        n_states : int
        degrees : iterable of int
            Total degrees to include, each >= 1 (e.g. ``(2, 4)`` for an even quartic).
        state_names : sequence of str, optional

        Returns
        -------
        PolynomialBasis
        """
        if n_states < 1:
            raise ValueError(f"n_states: expected >= 1, got {n_states}")
        degrees = sorted(set(int(d) for d in degrees))
        if not degrees or degrees[0] < 1:
            raise ValueError(f"degrees: expected total degrees >= 1, got {degrees}")
        rows = []
        for degree in degrees:
            # graded lexicographic order inside each degree, first state varying slowest
            rows += sorted((e for e in product(range(degree + 1), repeat=n_states) if sum(e) == degree),
                           reverse=True)
        return cls(np.array(rows), state_names)

    def _label(self, row: np.ndarray) -> str:
        parts = [name if e == 1 else f"{name}^{e}" for name, e in zip(self.state_names, row) if e]
        return "*".join(parts)

    def _check_state(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_states,):
            raise ValueError(f"x: expected shape ({self.n_states},), got {x.shape}")
        return x

    def evaluate(self, x: np.ndarray, phi_out: np.ndarray | None = None,
                 grad_out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """phi(x) and its Jacobian d phi / d x.

        Parameters
        ----------
        x : ndarray, shape (n_states,)
        phi_out : ndarray, shape (n_terms,), optional
            Where to write phi; default an internal buffer overwritten by the next call.
        grad_out : ndarray, shape (n_terms, n_states), optional
            Where to write the Jacobian, C-contiguous; default an internal buffer.

        Returns
        -------
        phi : ndarray, shape (n_terms,)
        grad : ndarray, shape (n_terms, n_states)
            ``grad[k, i] = d phi_k / d x_i``.
        """
        x = self._check_state(x)
        phi = self._phi if phi_out is None else phi_out
        grad = self._grad if grad_out is None else grad_out
        if phi.shape != (self.n_terms,) or grad.shape != (self.n_terms, self.n_states):
            raise ValueError(f"phi_out, grad_out: expected shapes ({self.n_terms},) and "
                             f"({self.n_terms}, {self.n_states}), got {phi.shape} and {grad.shape}")
        if not grad.flags.c_contiguous:
            raise ValueError("grad_out: expected a C-contiguous array")
        self.fill(x, phi, grad)
        return phi, grad

    def fill(self, x: np.ndarray, phi: np.ndarray, grad: np.ndarray) -> None:
        """``evaluate`` without argument checks, for per-step loops that own checked buffers.

        Parameters
        ----------
        x : ndarray of float, shape (n_states,)
        phi : ndarray, shape (n_terms,)
        grad : C-contiguous ndarray, shape (n_terms, n_states)
        """
        self.fill_value(x, self.fill_gradient(x, grad), phi)

    def fill_gradient(self, x: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """The Jacobian half of ``fill``, for a caller that needs phi less often than its gradient.

        Parameters
        ----------
        x : ndarray of float, shape (n_states,)
        grad : C-contiguous ndarray, shape (n_terms, n_states)

        Returns
        -------
        ndarray
            ``grad``.
        """
        grad[...] = (self._coefficient * np.prod(x ** self._lowered, axis=2)).T
        return grad

    def fill_value(self, x: np.ndarray, grad: np.ndarray, phi: np.ndarray) -> None:
        """The phi half of ``fill``, after ``fill_gradient(x, grad)`` at the same ``x``.

        Parameters
        ----------
        x : ndarray of float, shape (n_states,)
        grad : ndarray, shape (n_terms, n_states)
            The Jacobian at ``x`` (a basis may compute phi from it).
        phi : ndarray, shape (n_terms,)
        """
        np.prod(x ** self.exponents, axis=1, out=phi)

    def value(self, x: np.ndarray) -> np.ndarray:
        """phi(x) as a new array, shape (n_terms,)."""
        return self.evaluate(x)[0].copy()

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """d phi / d x as a new array, shape (n_terms, n_states)."""
        return self.evaluate(x)[1].copy()


class QuadraticBasis(PolynomialBasis):
    """Quadratic basis phi_k(x) = x_i x_j over chosen pairs i <= j.

    Parameters
    ----------
    n_states : int
    pairs : sequence of (int, int), optional
        The products to include, each with i <= j. Default: all n (n + 1) / 2 of them, in the order
        (0, 0), (0, 1), ..., (0, n-1), (1, 1), ... (the upper triangle row by row).
    drop : sequence of (int, int), optional
        Pairs removed from ``pairs`` (or from the full set), e.g. ``[(0, 1)]``.
    state_names : sequence of str, optional

    Attributes
    ----------
    pairs : ndarray of int, shape (n_terms, 2)

    Notes
    -----
    Evaluation is two small matrix products and a scaling: the Jacobian is a constant linear map
    of x, and phi = grad(phi) x / 2.
    """

    def __init__(self, n_states: int, pairs: Sequence[tuple[int, int]] | None = None,
                 drop: Sequence[tuple[int, int]] = (), state_names: Sequence[str] | None = None):
        if int(n_states) != n_states or n_states < 1:
            raise ValueError(f"n_states: expected an integer >= 1, got {n_states}")
        n_states = int(n_states)
        chosen = (list(combinations_with_replacement(range(n_states), 2)) if pairs is None
                  else [tuple(int(v) for v in p) for p in pairs])
        for name, group in (("pairs", chosen), ("drop", drop)):
            for p in group:
                if len(p) != 2 or not 0 <= p[0] <= p[1] < n_states:
                    raise ValueError(f"{name}: expected pairs (i, j) with 0 <= i <= j < {n_states}, got {p}")
        dropped = {tuple(int(v) for v in p) for p in drop}
        missing = dropped - set(chosen)
        if missing:
            raise ValueError(f"drop: pairs {sorted(missing)} are not in the basis")
        chosen = [p for p in chosen if p not in dropped]
        if not chosen:
            raise ValueError("pairs: the basis is empty after dropping")
        self.pairs = np.array(chosen, dtype=np.int64)
        exponents = np.zeros((len(chosen), n_states), dtype=np.int64)
        np.add.at(exponents, (np.arange(len(chosen))[:, None], self.pairs), 1)
        super().__init__(exponents, state_names)
        self._i, self._j = self.pairs[:, 0].copy(), self.pairs[:, 1].copy()
        # grad.flat = jacobian_map @ x: d(x_i x_j)/dx_i = x_j, d(x_i x_j)/dx_j = x_i (2 x_i if i == j)
        rows = np.arange(self.n_terms) * n_states
        self._jacobian_map = np.zeros((self.n_terms * n_states, n_states))
        np.add.at(self._jacobian_map, (rows + self._i, self._j), 1.0)
        np.add.at(self._jacobian_map, (rows + self._j, self._i), 1.0)

    def fill_gradient(self, x: np.ndarray, grad: np.ndarray) -> np.ndarray:
        """See ``PolynomialBasis.fill_gradient``."""
        # the Jacobian of quadratic terms is linear in x: one product with a constant map
        dot(self._jacobian_map, x, out=grad.reshape(-1))
        return grad

    def fill_value(self, x: np.ndarray, grad: np.ndarray, phi: np.ndarray) -> None:
        """See ``PolynomialBasis.fill_value``."""
        # phi is homogeneous of degree 2, so grad(phi) x = 2 phi (Euler's theorem)
        dot(grad, x, out=phi)
        phi *= 0.5

    def weights_to_matrix(self, weights: np.ndarray) -> np.ndarray:
        """Symmetric P with W^T phi(x) = x^T P x.

        Parameters
        ----------
        weights : ndarray, shape (n_terms,)

        Returns
        -------
        ndarray, shape (n_states, n_states)
            P_ii = W_(i,i), P_ij = P_ji = W_(i,j) / 2; entries of pairs not in the basis are 0.
        """
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (self.n_terms,):
            raise ValueError(f"weights: expected shape ({self.n_terms},), got {weights.shape}")
        matrix = np.zeros((self.n_states, self.n_states))
        half = np.where(self._i == self._j, 1.0, 0.5) * weights
        matrix[self._i, self._j] += half
        matrix[self._j, self._i] += np.where(self._i == self._j, 0.0, half)
        return matrix

    def matrix_to_weights(self, matrix: np.ndarray) -> np.ndarray:
        """Weights W with W^T phi(x) = x^T P x for a symmetric P.

        Parameters
        ----------
        matrix : ndarray, shape (n_states, n_states)
            Symmetric; its entries at pairs outside the basis must be zero (else no weights of
            this basis represent it).

        Returns
        -------
        ndarray, shape (n_terms,)
        """
        matrix = np.asarray(matrix, dtype=float)
        if matrix.shape != (self.n_states, self.n_states):
            raise ValueError(f"matrix: expected shape ({self.n_states}, {self.n_states}), got {matrix.shape}")
        if not np.allclose(matrix, matrix.T, rtol=1e-10, atol=1e-12 * max(1.0, np.abs(matrix).max())):
            raise ValueError("matrix: expected a symmetric matrix")
        outside = np.triu(np.ones((self.n_states, self.n_states), dtype=bool))
        outside[self._i, self._j] = False
        if np.any(np.abs(matrix[outside]) > 1e-12 * max(1.0, np.abs(matrix).max())):
            raise ValueError("matrix: has non-zero entries at pairs this basis does not contain")
        return np.where(self._i == self._j, 1.0, 2.0) * matrix[self._i, self._j]


def paper_basis(state_names: Sequence[str] | None = ("z1a", "z1b", "z2a", "z2b")) -> QuadraticBasis:
    """The paper's 9-term quadratic basis for its 4-state error system (section 4.1).

    The full quadratic basis in 4 states has 10 terms but the paper sizes W1, W2 as 9. This drops
    zeta1a * zeta1b (state 0 times state 1): its gradient has no zeta2 component, and since the
    input enters through zeta2 only (G_u = [0; Z], eq 16) it cannot change the actor (30).
    """
    return QuadraticBasis(4, drop=[(0, 1)], state_names=state_names)


def full_error_basis(state_names: Sequence[str] | None = ("z1a", "z1b", "z2a", "z2b")) -> QuadraticBasis:
    """All 10 quadratic terms of the 4-state error system: the paper's 9 and zeta1a * zeta1b.

    The added term cannot change the actor (``paper_basis``), but a critic needs it to hold the
    value of a policy that couples the two channels (any policy away from e = 0, where kappa(e)
    and E mix them): without it a least-squares evaluation bends z1a^2 and z1b^2 to make up and
    comes out not positive definite.
    """
    return QuadraticBasis(4, state_names=state_names)
