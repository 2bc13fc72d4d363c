"""The batched learning IRL+DO hands each cell's learning back to its per-robot controller (issue 20).

``run_batch`` concludes a learning cell from the per-robot ``IrlDoController`` its batch was built
from: its ``weight_set()`` (the final weights, the weights file) and its learner's
``least_squares_fixed_point()`` (the fixed-point metrics). ``LearningIrlDoBatch`` writes them back as
a cell retires; here they must be those of the cell's run alone, bit for bit, in a cell that ends
early, one that meets the singular line (its learner does not step in that call alone) and one
that runs to the end. The replay and the cells are tests/test_batch_controllers.py's.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from controllers.wmr.batch import LearningIrlDoBatch, batch_of
from controllers.wmr.irl_do import IrlDoController, paper_settings
from test_batch_controllers import (BASE, GRADIENT_CELLS, LEARNING, LEARNING_CELLS, LEARNING_STEPS, LIBM_TRIG, Cell,
                                    _drive, _replay)


def _watched(cells: list[Cell]) -> tuple[list[Cell], list[IrlDoController]]:
    """The cells with builders that keep what they built (the per-robot controllers run alone)."""
    built: list[IrlDoController] = []

    def keeping(build):
        def make():
            built.append(build())
            return built[-1]
        return make
    return [replace(cell, build=keeping(cell.build)) for cell in cells], built


def _fixed_point(controller: IrlDoController):
    point = controller.learner.least_squares_fixed_point()
    return None if point is None else point.tolist()


VALUE_ITERATION = replace(LEARNING, improvement="value_iteration")
SINGULAR_LEARNING = paper_settings()
HANDED_BACK_MIXES = {
    "least_squares": (LEARNING_CELLS, LEARNING_STEPS),
    "value_iteration": ([Cell(lambda: IrlDoController(BASE, VALUE_ITERATION), seed=3, pose=(0.0, -0.5, 0.0)),
                         Cell(lambda: IrlDoController(BASE, VALUE_ITERATION), seed=3, pose=(0.0, -0.5, 0.0),
                              nan_at=4500)], 5000),
    "gradient": (GRADIENT_CELLS, 1500),
    # the printed controller (L = 0, the plain inverse): "singular" at 0.3 s from the first pose
    "singular": ([Cell(lambda: IrlDoController(BASE, SINGULAR_LEARNING), seed=1, pose=(0.3, -0.5, 0.0)),
                  Cell(lambda: IrlDoController(BASE, SINGULAR_LEARNING), seed=2, pose=(0.0, -0.5, 0.2))], 3000),
}


@pytest.mark.parametrize("mix", HANDED_BACK_MIXES)
def test_a_retired_learning_cell_hands_back_the_weights_and_the_record_of_its_run_alone(mix):
    if not LIBM_TRIG:
        pytest.skip("numpy's sin/cos/atan2 differ from math's in the last bit on this build (a SIMD libm)")
    cells, steps = HANDED_BACK_MIXES[mix]
    watched, alone = _watched(cells)
    records = [_drive(cell, steps) for cell in watched]
    batch = batch_of([cell.build() for cell in cells])
    assert isinstance(batch, LearningIrlDoBatch)
    batch.reset([cell.seed for cell in cells])
    _replay(batch, records)
    for i, (single, handed) in enumerate(zip(alone, batch.cells)):
        ours, theirs = handed.weight_set(), single.weight_set()
        assert np.array_equal(ours.critic, theirs.critic, equal_nan=True), i
        assert np.array_equal(ours.actor, theirs.actor, equal_nan=True), i
        assert ours.labels == theirs.labels and ours.metadata == theirs.metadata
        gram, single_gram = handed.learner._gram, single.learner._gram
        if single_gram is not None:
            assert np.array_equal(gram.gram, single_gram.gram, equal_nan=True), i
            assert (gram.windows, gram.accepted, gram.rejected) == (single_gram.windows, single_gram.accepted,
                                                                    single_gram.rejected), i
            assert np.array_equal(gram.eigenvalues, single_gram.eigenvalues, equal_nan=True), i
        assert _fixed_point(handed) == _fixed_point(single), i
    # what the mixes go through (else the equality proves less): weights that moved, cells that end
    # before the others (a NaN, the singular line), a policy-iteration fixed point
    starts = [cell.build() for cell in cells]
    for start, cell in zip(starts, cells):
        start.reset(cell.seed)
    assert any(not np.array_equal(c.learner.weights, s.learner.weights) for c, s in zip(alone, starts))
    assert len({len(record[1]) for record in records}) > 1
    if mix == "singular":
        assert records[0][3] == "singular"
    if mix == "least_squares":
        assert any(_fixed_point(c) is not None for c in alone)
