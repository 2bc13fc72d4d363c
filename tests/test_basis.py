"""Value-function bases: gradients against finite differences, the weights <-> P map, the paper's basis."""

import numpy as np
import pytest

from controllers.basis import PolynomialBasis, QuadraticBasis, paper_basis

RNG_SEED = 11


def finite_difference_jacobian(basis, x, step=1e-6):
    columns = []
    for i in range(basis.n_states):
        e = np.zeros(basis.n_states)
        e[i] = step
        columns.append((basis.value(x + e) - basis.value(x - e)) / (2 * step))
    return np.stack(columns, axis=1)


@pytest.mark.parametrize("basis", [QuadraticBasis(3), paper_basis(), QuadraticBasis(4, pairs=[(0, 3), (2, 2)]),
                                   PolynomialBasis.of_degrees(3, (2, 4)),
                                   PolynomialBasis(np.array([[3, 0], [1, 2], [0, 1]]))],
                         ids=["full3", "paper9", "pairs", "quartic", "mixed"])
def test_gradient_matches_finite_differences(basis):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        x = rng.normal(size=basis.n_states)
        np.testing.assert_allclose(basis.gradient(x), finite_difference_jacobian(basis, x), rtol=1e-6, atol=1e-8)


def test_quadratic_basis_agrees_with_its_general_monomial_form():
    quadratic = QuadraticBasis(4, drop=[(1, 3)])
    general = PolynomialBasis(quadratic.exponents)
    x = np.random.default_rng(RNG_SEED).normal(size=4)
    np.testing.assert_allclose(quadratic.value(x), general.value(x), rtol=1e-14)
    np.testing.assert_allclose(quadratic.gradient(x), general.gradient(x), rtol=1e-14)


def test_weights_and_matrix_describe_the_same_quadratic_form():
    basis = QuadraticBasis(3)
    rng = np.random.default_rng(RNG_SEED)
    weights = rng.normal(size=basis.n_terms)
    matrix = basis.weights_to_matrix(weights)
    np.testing.assert_array_equal(matrix, matrix.T)
    for _ in range(5):
        x = rng.normal(size=3)
        assert weights @ basis.value(x) == pytest.approx(x @ matrix @ x, rel=1e-12)
    np.testing.assert_allclose(basis.matrix_to_weights(matrix), weights, rtol=1e-14)


def test_paper_basis_drops_the_zeta1_product_which_cannot_move_the_actor():
    """With G_u = [0; Z] (eq 16) the actor (30) of the full 10-term basis equals the 9-term one's."""
    basis, full = paper_basis(), QuadraticBasis(4)
    assert basis.n_terms == 9 and "z1a*z1b" not in basis.labels
    rng = np.random.default_rng(RNG_SEED)
    g = np.vstack([np.zeros((2, 2)), rng.normal(size=(2, 2))])
    kept = [i for i, p in enumerate(full.pairs.tolist()) if p != [0, 1]]
    for _ in range(5):
        x, weights = rng.normal(size=4), rng.normal(size=10)
        actor_full = g.T @ full.gradient(x).T @ weights
        actor_nine = g.T @ basis.gradient(x).T @ weights[kept]
        np.testing.assert_allclose(actor_nine, actor_full, rtol=1e-12)


def test_matrix_outside_a_subset_basis_is_refused():
    basis = paper_basis()
    matrix = np.eye(4)
    matrix[0, 1] = matrix[1, 0] = 0.3
    with pytest.raises(ValueError, match="matrix"):
        basis.matrix_to_weights(matrix)


def test_of_degrees_counts_monomials():
    assert PolynomialBasis.of_degrees(2, (2, 4)).n_terms == 3 + 5
    assert PolynomialBasis.of_degrees(3, (2,)).n_terms == 6


def test_evaluate_writes_into_given_buffers():
    basis = paper_basis()
    phi, grad = np.empty(9), np.empty((9, 4))
    x = np.arange(1.0, 5.0)
    out_phi, out_grad = basis.evaluate(x, phi, grad)
    assert out_phi is phi and out_grad is grad
    np.testing.assert_allclose(phi, basis.value(x))


@pytest.mark.parametrize("make, message", [
    (lambda: QuadraticBasis(0), "n_states"),
    (lambda: QuadraticBasis(2, pairs=[(1, 0)]), "pairs"),
    (lambda: QuadraticBasis(2, drop=[(0, 0), (1, 1), (0, 1)]), "empty"),
    (lambda: QuadraticBasis(2, pairs=[(0, 0)], drop=[(1, 1)]), "drop"),
    (lambda: PolynomialBasis(np.array([[0, 0], [1, 1]])), "constant"),
    (lambda: PolynomialBasis(np.array([[1, 1], [1, 1]])), "distinct"),
    (lambda: PolynomialBasis(np.array([[-1, 2]])), "non-negative"),
    (lambda: QuadraticBasis(2, state_names=["a"]), "state_names"),
    (lambda: QuadraticBasis(2).value(np.zeros(3)), "x"),
    (lambda: QuadraticBasis(2).weights_to_matrix(np.ones(2)), "weights"),
])
def test_bad_arguments_raise_value_error_naming_them(make, message):
    with pytest.raises(ValueError, match=message):
        make()
