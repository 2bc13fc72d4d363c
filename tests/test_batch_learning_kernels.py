"""The batched learner's compiled kernels (controllers.batch_irl, LearningIrlDoBatch) give the numpy
path's bits: each batch is built once normally and once in ``compiled.numpy_only()``, fed the same
recorded inputs, and every output must be equal (torques, signals, weights, Gram, window metrics,
the supervisor's state, what is handed back). The sums a kernel takes over from BLAS are checked
on their own against the BLAS call, on random values with the edge cases (non-finite, tiny, huge).
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction

import numpy as np
import pytest

from controllers import compiled
from controllers import batch_irl
from controllers.batch_irl import (BatchLeastSquaresLearner, _actor_input_and_cost_kernel, _dot,
                                   _dot_sums_reproduced, _gemm_sums_reproduced, _one_term_map_product_kernel)
from controllers.wmr.batch import LearningIrlDoBatch, batch_of
from controllers.wmr.irl_do import IrlDoController
from test_batch_controllers import (BASE, DIRECT_CELLS, GRADIENT_CELLS, LEARNING, LEARNING_CELLS, LEARNING_STEPS,
                                    PAPER_CELLS, Cell, _drive, _model, _replay)
from test_batch_learning import HANDED_BACK_MIXES
from test_compiled import needs_numba

VALUE_ITERATION = replace(LEARNING, improvement="value_iteration")
MIXES = {
    "least_squares_supervisor": (LEARNING_CELLS, LEARNING_STEPS),
    "least_squares_direct": (DIRECT_CELLS, 3000),
    "value_iteration": ([Cell(lambda: IrlDoController(BASE, VALUE_ITERATION), seed=3, pose=(0.0, -0.5, 0.0)),
                         Cell(lambda: IrlDoController(_model(1.1), replace(VALUE_ITERATION, value_iteration_step=0.3)),
                              seed=4),
                         Cell(lambda: IrlDoController(BASE, VALUE_ITERATION), seed=3, pose=(0.0, -0.5, 0.0),
                              nan_at=4500)], 5000),
    "gradient": (GRADIENT_CELLS, 1500),
    "paper_31_printed": (PAPER_CELLS, 1500),
    "singular": HANDED_BACK_MIXES["singular"],
}


def _chosen_kernels(batch: LearningIrlDoBatch) -> list[tuple[object, bool]]:
    """Each kernel the batch chose (or None), with whether it is to be chosen where kernels are on: those
    that take over BLAS sums only where this machine's BLAS gives the same bits."""
    learner = batch.learner
    gemm = compiled.AVAILABLE and _gemm_sums_reproduced(4, 2, 10)
    dot = compiled.AVAILABLE and _dot_sums_reproduced(4)
    kernels = [(batch._inputs_kernel, True), (learner._gradient_kernel, True), (learner._actor_kernel, dot),
               (learner._products_kernel, gemm)]
    if learner.probe is not None:
        kernels.append((learner.probe._kernel, True))
    if isinstance(learner, BatchLeastSquaresLearner):
        kernels += [(learner._record_kernel, True), (learner._pull_kernel, True), (learner._window_d_kernel, gemm)]
    if learner.supervisor is not None:
        kernels.append((learner.supervisor._kernel, True))
    return kernels


def _learning_state(batch: LearningIrlDoBatch) -> dict:
    learner = batch.learner
    state = {"weights": learner.weights, "bellman_residual": learner.bellman_residual,
             "handed_back": [c.learner.weights for c in batch.cells]}
    if isinstance(learner, BatchLeastSquaresLearner):
        state.update(gram=learner.gram, signals=learner.least_squares_signals, window_cost=learner._window_cost,
                     window_input=learner._window_input, window_d=learner._window_d,
                     handed_back_gram=[c.learner._gram.gram for c in batch.cells])
    supervisor = learner.supervisor
    if supervisor is not None:
        state.update(mode=supervisor.mode, handover_time=supervisor.handover_time,
                     fallback_count=supervisor.fallback_count, window_error=supervisor._window_error)
    return state


@pytest.mark.parametrize("mix", MIXES)
def test_the_kernels_give_every_output_of_the_numpy_path(mix):
    cells, steps = MIXES[mix]
    records = [_drive(cell, steps) for cell in cells]
    compiled_batch = batch_of([cell.build() for cell in cells])
    with compiled.numpy_only():
        numpy_batch = batch_of([cell.build() for cell in cells])
    assert isinstance(compiled_batch, LearningIrlDoBatch) and isinstance(numpy_batch, LearningIrlDoBatch)
    assert all(k is None for k, _ in _chosen_kernels(numpy_batch))
    assert all((k is not None) == (compiled.active() and where) for k, where in _chosen_kernels(compiled_batch))
    outputs = []
    for batch in (compiled_batch, numpy_batch):
        batch.reset([cell.seed for cell in cells])
        outputs.append(_replay(batch, records))
    (torques, signals, faults), (numpy_torques, numpy_signals, numpy_faults) = outputs
    assert np.array_equal(torques, numpy_torques, equal_nan=True)
    assert np.array_equal(signals, numpy_signals, equal_nan=True)
    assert faults == numpy_faults
    state, numpy_state = _learning_state(compiled_batch), _learning_state(numpy_batch)
    for name, value in state.items():
        assert np.array_equal(value, numpy_state[name], equal_nan=True), name


def test_the_mixes_end_as_their_names_say():
    """What the equality above goes through: faults, a hand-over, evaluations."""
    faults = {mix: [_drive(cell, steps)[3] for cell in cells] for mix, (cells, steps) in MIXES.items()}
    assert "singular" in faults["singular"] and "non_finite" in faults["least_squares_supervisor"]
    assert "non_finite" in faults["value_iteration"] and "non_finite" in faults["gradient"]


def _edge_values(rng: np.random.Generator, shape: tuple) -> np.ndarray:
    """Normal draws scaled over 1e-200..1e200, with some zeros, infinities and NaNs."""
    values = rng.normal(size=shape) * 10.0 ** rng.integers(-200, 200, shape)
    picks = rng.random(shape)
    values[picks < 0.02] = 0.0
    values[(picks >= 0.02) & (picks < 0.025)] = np.inf
    values[(picks >= 0.025) & (picks < 0.03)] = -np.inf
    values[(picks >= 0.03) & (picks < 0.035)] = np.nan
    return values


@needs_numba
def test_the_state_cost_keeps_the_blas_dot_of_four_terms_and_the_actor_input_its_product():
    rng = np.random.default_rng(11)
    n = 20000
    x, products = _edge_values(rng, (n, 4)), _edge_values(rng, (n, 2, 1))
    scalar, rinv = rng.uniform(0.1, 10.0, n), -0.5 / rng.uniform(0.1, 10.0, (n, 2))
    u_actor, state_cost = np.zeros((n, 2)), np.zeros(n)
    _actor_input_and_cost_kernel(rinv, products, scalar, x, u_actor, state_cost)
    with np.errstate(all="ignore"):
        assert np.array_equal(state_cost, scalar * _dot(x, x), equal_nan=True)
        assert np.array_equal(u_actor, rinv * products[:, :, 0], equal_nan=True)


@needs_numba
def test_the_quadratic_jacobian_map_product_is_the_blas_product_with_non_finite_states_too():
    learner = batch_of([IrlDoController(BASE, LEARNING) for _ in range(2)]).learner
    linear_map = learner._jacobian_map
    assert np.count_nonzero(linear_map, axis=1).max() == 1 and set(np.unique(linear_map)) == {0.0, 1.0, 2.0}
    x = _edge_values(np.random.default_rng(12), (20000, 4))
    out = np.zeros((len(x), len(linear_map)))
    _one_term_map_product_kernel(learner._gradient_columns, learner._gradient_coefficients, linear_map, x, out)
    with np.errstate(all="ignore"):
        blas = np.matmul(linear_map, x[:, :, None])[:, :, 0]
    assert np.array_equal(out, blas, equal_nan=True)


def test_the_learners_inputs_equal_the_numpy_path_on_random_layer_values():
    """x, G, the applied input, the behaviour input and the supervisor's error (np.hypot in the kernel)."""
    n = 64
    compiled_batch = batch_of([IrlDoController(BASE, LEARNING) for _ in range(n)])
    with compiled.numpy_only():
        numpy_batch = batch_of([IrlDoController(BASE, LEARNING) for _ in range(n)])
    rng = np.random.default_rng(13)
    rows = compiled_batch.layer.values.shape[0]
    for _ in range(50):
        v, applied = _edge_values(rng, (rows, n)), _edge_values(rng, (n, 2))
        outputs = _edge_values(rng, (10, n))
        compiled_batch._outputs[:], numpy_batch._outputs[:] = outputs, outputs
        with np.errstate(all="ignore"):   # as in the batch's call
            got = compiled_batch._learner_inputs(v, applied)
            expected = numpy_batch._learner_inputs(v, applied)
        for name, a, b in zip(("x", "G", "u_applied", "behaviour", "error"), got, expected):
            assert np.array_equal(a, b, equal_nan=True), name
        assert np.array_equal(compiled_batch._ud_then, numpy_batch._ud_then, equal_nan=True)


_fma = compiled.fused_multiply_add


def _fused(a, b, c, out):
    for i in range(a.shape[0]):
        out[i] = _fma(a[i], b[i], c[i])


_FUSED = compiled.kernel(_fused)


@needs_numba
def test_the_fused_multiply_add_rounds_once():
    rng = np.random.default_rng(14)
    a, b, c = rng.normal(size=(3, 2000))
    out = np.zeros(2000)
    _FUSED(a, b, c, out)
    exact = [float(Fraction(x) * Fraction(y) + Fraction(z)) for x, y, z in zip(a.tolist(), b.tolist(), c.tolist())]
    assert np.array_equal(out, exact)
    assert np.count_nonzero(out != a * b + c) > 0   # rounded twice: not the same


@needs_numba
def test_the_blas_sums_are_checked_against_this_machines_blas_and_the_checks_can_refuse(monkeypatch):
    """The fused chains reproduce OpenBLAS's dgemm here (AVX2 FMA kernels); a 1-input learner's G^T
    grad(phi)^T is a vector-matrix product (dgemv, other sums): refused, as a sum without fusing. The
    unfused x.x is a ddot's below 16 terms, not from 16 on (blocked sums)."""
    if not (_gemm_sums_reproduced(4, 2, 10) and _dot_sums_reproduced(4)):
        pytest.skip("this machine's BLAS sums differ from the kernels': they are not chosen (the numpy path runs)")
    assert not _gemm_sums_reproduced(3, 1, 6)
    assert not _dot_sums_reproduced(16)

    def unfused_window_d(window_d, pairs, rinv_pair, half_h):
        weighted = np.matmul(rinv_pair[:, None] * half_h.reshape(1, -1, 1, 1), pairs)
        window_d += np.einsum("nsli,nslj->nij", pairs, weighted)
    monkeypatch.setattr(batch_irl, "_add_window_d_kernel", unfused_window_d)
    assert not _gemm_sums_reproduced.__wrapped__(4, 2, 10)
