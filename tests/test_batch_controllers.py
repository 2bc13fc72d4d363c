"""The batch controllers (controllers.batch, controllers.wmr.batch) against the per-robot ones.

Each per-robot controller is driven for a few seconds on a planar unicycle with the nominal wheel
dynamics (numpy only, below), its inputs recorded; the batch is then fed the same inputs, cell by
cell, and must give the same torques and signals, bit for bit, with cells that differ in gains,
look-ahead, model, seeds and trajectory, one that meets the singular line and one whose sensor
goes NaN. A cell must also give the same bits in batches of 1, 7 and 64.
"""

from __future__ import annotations

import contextlib
import functools
import math
import traceback
from dataclasses import dataclass, replace

import numpy as np
import pytest

from controllers import compiled
from controllers.batch import BatchReference, BatchSensed, PerCellBatch
from controllers.interface import ReferenceSample
from controllers.wmr.batch import (BatchTrackingLayer, FrozenIrlDoBatch, KanayamaBatch, LearningIrlDoBatch, batch_key,
                                   batch_of)
from controllers.wmr.irl_do import (IrlDoController, IrlDoSettings, learning_direct_settings,
                                    learning_gradient_settings, learning_settings, paper_settings)
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.lqr_reference import reference_controller
from controllers.wmr.tracking import NominalModel, TrackingLayer

DT = 1e-3
STEPS = 1500

# The batch's sin, cos, atan2 are numpy's, the per-robot controllers' math's: equal to the bit only
# where numpy's build uses the system libm (here). A SIMD libm (e.g. SVML on AVX-512) can differ in
# the last bit, and then no bit-for-bit comparison holds.
_ANGLES = np.random.default_rng(0).uniform(-20.0, 20.0, 20000)
LIBM_TRIG = (np.array_equal(np.cos(_ANGLES), [math.cos(a) for a in _ANGLES])
             and np.array_equal(np.sin(_ANGLES), [math.sin(a) for a in _ANGLES])
             and np.array_equal(np.arctan2(_ANGLES, _ANGLES[::-1]),
                                [math.atan2(a, b) for a, b in zip(_ANGLES, _ANGLES[::-1])]))
BASE = NominalModel(0.15, 0.3, ((0.4825, -0.225), (-0.225, 0.4825)), 0.075)


def _model(scale: float) -> NominalModel:
    """BASE with the inertia scaled (a payload)."""
    (a, b), (c, d) = BASE.inertia
    return NominalModel(0.15, 0.3, ((a * scale, b * scale), (c * scale, d * scale)), 0.075 * scale)


@dataclass(frozen=True)
class Cell:
    """One robot's run: its controller's builder, seed, start pose, circle and a NaN glitch step."""

    build: object
    seed: int = 0
    pose: tuple = (0.0, -0.3, 0.0)
    radius: float = 2.0
    speed: float = 1.0
    nan_at: int | None = None


def _reference(cell: Cell, t: float) -> ReferenceSample:
    w = cell.speed / cell.radius
    c, s = math.cos(w * t), math.sin(w * t)
    return ReferenceSample(np.array([cell.radius * s, cell.radius * (1 - c)]),
                           np.array([cell.speed * c, cell.speed * s]),
                           np.array([-cell.speed * w * s, cell.speed * w * c]))


class _Sensed:
    def __init__(self):
        self.time = 0.0
        self.pose, self.velocity = np.zeros(3), np.zeros(3)
        self.wheel_angle, self.wheel_rate, self.applied_torque = np.zeros(2), np.zeros(2), np.zeros(2)


@functools.lru_cache(maxsize=None)
def _drive(cell: Cell, steps: int = STEPS):
    """Run the per-robot controller on the unicycle; returns its inputs and outputs per step, up to
    and including the step it faulted at (or stops: a NaN glitch's command ends the run)."""
    controller = cell.build()
    model = controller.model if isinstance(controller, KanayamaController) else controller.layer.model
    m_inv = np.linalg.inv(model.inertia_matrix)
    r, b, c_b = model.wheel_radius, model.half_track, model.coriolis_coefficient
    controller.reset(cell.seed)
    sensed = _Sensed()
    sensed.pose[:] = cell.pose
    width = sum(controller.signal_sizes.values())
    inputs = {name: [] for name in ("pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque",
                                    "position", "ref_velocity", "acceleration")}
    torques, signals = [], []
    rng = np.random.default_rng(cell.seed)
    for k in range(steps):
        t = k * DT
        sensed.time = t
        reference = _reference(cell, t)
        if k == cell.nan_at:
            sensed.pose[0] = math.nan
        for name in ("pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque"):
            inputs[name].append(getattr(sensed, name).copy())
        inputs["position"].append(reference.position)
        inputs["ref_velocity"].append(reference.velocity)
        inputs["acceleration"].append(reference.acceleration)
        tau = np.array(controller(t, sensed, reference), dtype=float)
        row = np.zeros(width)
        controller.write_signals(row)
        torques.append(tau)
        signals.append(row)
        if controller.fault is not None or not np.all(np.isfinite(tau)):
            break
        # the plant: saturation, nominal wheel dynamics with a disturbance, no slip (eqs 1-4)
        applied = np.clip(tau, -5.0, 5.0)
        nu = sensed.wheel_rate
        w = 0.5 * r / b * (nu[0] - nu[1])
        disturbance = 0.3 * np.sin(2.0 * t + np.array([0.0, 1.0])) + 0.01 * rng.standard_normal(2)
        nu_dot = m_inv @ (applied - c_b * w * np.array([nu[1], -nu[0]]) - disturbance)
        v = 0.5 * r * (nu[0] + nu[1])
        x, y, th = sensed.pose
        sensed.velocity[:] = v * math.cos(th), v * math.sin(th), w
        sensed.pose[:] = x + DT * v * math.cos(th), y + DT * v * math.sin(th), th + DT * w
        sensed.wheel_angle += DT * nu
        sensed.wheel_rate += DT * nu_dot
        sensed.applied_torque[:] = applied
    return ({name: np.array(rows) for name, rows in inputs.items()}, np.array(torques), np.array(signals),
            controller.fault)


def _replay(batch, records):
    """Feed the recorded inputs of each cell to ``batch`` in lockstep; returns its torques and signals
    (steps, N, .) and the faults. A cell is retired after its last recorded step (as the runner does);
    it is then fed NaN, which must not reach the others."""
    n = len(records)
    steps = max(len(rec[1]) for rec in records)
    width = sum(batch.signal_sizes.values())
    sensed = BatchSensed.zeros(n)
    reference = BatchReference(np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2)))
    torques, signals = np.full((steps, n, 2), np.nan), np.full((steps, n, width), np.nan)
    out = np.zeros((n, width))
    for k in range(steps):
        sensed.time = k * DT
        for i, (inputs, tau, _, _) in enumerate(records):
            if k < len(tau):
                for name in ("pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque"):
                    getattr(sensed, name)[i] = inputs[name][k]
                reference.position[i] = inputs["position"][k]
                reference.velocity[i] = inputs["ref_velocity"][k]
                reference.acceleration[i] = inputs["acceleration"][k]
            else:
                sensed.pose[i] = np.nan
        torques[k] = batch(k * DT, sensed, reference)
        batch.write_signals(out)
        signals[k] = out
        batch.retire([i for i, rec in enumerate(records) if len(rec[1]) == k + 1])
    return torques, signals, list(batch.faults)


def _assert_cells_equal(records, torques, signals, faults):
    if not LIBM_TRIG:
        pytest.skip("numpy's sin/cos/atan2 differ from math's in the last bit on this build (a SIMD libm)")
    for i, (_, tau, rows, fault) in enumerate(records):
        steps = len(tau)
        assert np.array_equal(torques[:steps, i], tau, equal_nan=True), f"cell {i}: torques differ"
        assert np.array_equal(signals[:steps, i], rows, equal_nan=True), f"cell {i}: signals differ"
        if fault is not None:
            assert faults[i] == fault, f"cell {i}: fault {faults[i]!r}, alone {fault!r}"


def _kanayama(**gains):
    model = gains.pop("model", BASE)
    return lambda: KanayamaController(model, **gains)


def _frozen(settings: IrlDoSettings, model: NominalModel = BASE):
    return lambda: reference_controller(model, settings)


def _frozen_weights(settings: IrlDoSettings, weights, model: NominalModel = BASE):
    return lambda: IrlDoController(model, replace(settings, learning=False), weights, weights)


KANAYAMA_CELLS = [
    Cell(_kanayama()),
    Cell(_kanayama(k_x=3.0, k_y=6.0, torque_limit=2.0), pose=(0.2, -0.5, 0.3), radius=1.5),
    Cell(_kanayama(k_theta=2.0, k_p=30.0, k_i=0.0, model=_model(1.4)), pose=(-0.3, 0.1, -0.4), speed=1.3),
    Cell(_kanayama(torque_limit=0.5), pose=(1.0, -1.0, 2.0)),                 # saturated: integral frozen
    Cell(_kanayama(), pose=(0.0, -0.4, 0.1), nan_at=700),                    # a NaN fix ends this one
    Cell(_kanayama(k_i=250.0, model=_model(0.8)), radius=3.0, speed=0.6),
    Cell(_kanayama(), speed=0.0),                                            # a reference at rest
]

REFERENCE = IrlDoSettings()
FROZEN_CELLS = [
    Cell(_frozen(REFERENCE)),
    Cell(_frozen(replace(REFERENCE, look_ahead=0.2, lam=3.0, observer_gain=100.0, torque_limit=3.0), _model(1.3)),
         pose=(0.2, -0.6, 0.4), radius=1.5),
    Cell(_frozen(replace(REFERENCE, look_ahead=0.02, det_threshold=3e-3, damping=2e-4)),
         pose=(0.0, -0.05, 1.5)),                                            # starts on the axle line: damped
    Cell(_frozen(replace(REFERENCE, torque_limit=0.8)), pose=(1.0, -1.0, 2.5)),   # saturated
    Cell(_frozen(REFERENCE), pose=(0.1, -0.2, 0.0), nan_at=600),             # non_finite
    Cell(_frozen(replace(REFERENCE, look_ahead=0.5, lam=1.0), _model(0.7)), speed=1.4, radius=2.5),
    Cell(_frozen(REFERENCE), speed=0.0, pose=(0.3, 0.3, -1.0)),
]
_W = np.array([2.0, 0.3, 1.0, 0.0, 1.5, 0.0, 0.4, 0.0, 0.5])
PAPER_FROZEN = replace(REFERENCE, look_ahead=0.0, singularity="none", observer_input="compensation_only")
SINGULAR_CELLS = [
    Cell(_frozen_weights(PAPER_FROZEN, _W), pose=(0.0, -0.5, 0.2)),
    Cell(_frozen_weights(PAPER_FROZEN, 2 * _W), pose=(-0.4, -0.5, 0.0)),   # e1 = 0 soon: singular
    Cell(_frozen_weights(replace(PAPER_FROZEN, observer_gain=50.0), _W), pose=(0.0, 0.0, math.pi / 2)),
]
KNOWN_TERMS = replace(REFERENCE, observer_model="known_terms", observer_gain=500.0)
KNOWN_CELLS = [Cell(_frozen(KNOWN_TERMS)),
               Cell(_frozen(replace(KNOWN_TERMS, look_ahead=0.25)), pose=(0.3, -0.5, 0.5), nan_at=400),
               Cell(_frozen(replace(KNOWN_TERMS, lam=1.5)), pose=(0.0, 0.2, 0.0))]
WHEELS = replace(REFERENCE, disturbance_observer=False, velocity_source="wheels")
NO_OBSERVER = [Cell(_frozen(WHEELS)), Cell(_frozen(replace(WHEELS, look_ahead=0.4)), pose=(0.5, -0.5, 1.0))]


# the learning preset with a quicker hand-over (2 windows, 50%, 0.3 m), so that a 6 s run hands over
LEARNING = replace(learning_settings(), handover_windows=2, handover_actor_tolerance=0.5, handover_error=0.3,
                   fallback_error=0.4)
LEARNING_STEPS = 6000
LEARNING_CELLS = [
    Cell(lambda: IrlDoController(BASE, LEARNING), seed=3, pose=(0.0, -0.5, 0.0)),          # hands over at 5.4 s
    Cell(lambda: IrlDoController(_model(1.2), replace(LEARNING, probe_amplitude=0.2, actor_gain=8.0,
                                                      handover_error=0.2)), seed=4, pose=(0.2, -0.4, 0.3)),
    Cell(lambda: IrlDoController(BASE, replace(LEARNING, conditioning_gate=1e-3, forgetting_time=5.0,
                                               behaviour_position_gain=0.3, learn_after=0.9)), seed=5),
    Cell(lambda: IrlDoController(BASE, replace(LEARNING, input_cost=2.0, state_cost=0.5, probe_stop=1.1,
                                               fallback_error=0.35)),
         seed=6, radius=1.2, speed=1.2, pose=(0.0, -0.1, 0.2)),
    Cell(lambda: IrlDoController(BASE, LEARNING), seed=3, pose=(0.0, -0.5, 0.0), nan_at=5800),  # falls back, ends
]
DIRECT = learning_direct_settings()
DIRECT_CELLS = [Cell(lambda: IrlDoController(BASE, DIRECT), seed=1, pose=(0.0, 0.0, 0.0)),
                Cell(lambda: IrlDoController(_model(0.9), replace(DIRECT, positive_definite_check=False,
                                                                  probe_amplitude=0.3)), seed=2, pose=(0.1, -0.1, 0.1))]


GRADIENT = learning_gradient_settings()
GRADIENT_CELLS = [Cell(lambda: IrlDoController(BASE, GRADIENT), seed=3),
                  Cell(lambda: IrlDoController(_model(1.2), replace(GRADIENT, probe_amplitude=0.2, critic_gain=3e3,
                                                                    actor_gain=4.0, learn_after=0.5)),
                       seed=4, pose=(0.2, -0.4, 0.3)),
                  Cell(lambda: IrlDoController(BASE, GRADIENT), seed=5, nan_at=500)]
PAPER = paper_settings(look_ahead=0.2, singularity="damped")     # (25)-(29) printed, (31), (33) as printed
PAPER_CELLS = [Cell(lambda: IrlDoController(BASE, PAPER), seed=1),
               Cell(lambda: IrlDoController(_model(0.8), replace(PAPER, critic_gain=5.0, lam=1.0)), seed=2,
                    pose=(0.3, -0.3, 0.4))]
COMPLETED_CELLS = [Cell(lambda: IrlDoController(BASE, IrlDoSettings()), seed=8),
                   Cell(lambda: IrlDoController(BASE, IrlDoSettings(window=0.05, actor_gain=3.0)), seed=9,
                        pose=(0.5, -0.5, 0.0))]


@pytest.mark.parametrize("cells, kind", [(KANAYAMA_CELLS, KanayamaBatch), (FROZEN_CELLS, FrozenIrlDoBatch),
                                         (SINGULAR_CELLS, FrozenIrlDoBatch), (KNOWN_CELLS, FrozenIrlDoBatch),
                                         (NO_OBSERVER, FrozenIrlDoBatch)],
                         ids=["kanayama", "reference", "paper_singular", "known_terms", "no_observer"])
def test_a_batch_of_mixed_cells_equals_the_per_robot_controllers_bit_for_bit(cells, kind):
    records = [_drive(cell) for cell in cells]
    batch = batch_of([cell.build() for cell in cells])
    assert isinstance(batch, kind)
    batch.reset([cell.seed for cell in cells])
    _assert_cells_equal(records, *_replay(batch, records))


def test_the_mixes_exercise_what_they_claim():
    """The singular, NaN, saturated and damped cases happen (else the equality above proves less)."""
    singular = [_drive(cell)[3] for cell in SINGULAR_CELLS]
    assert "singular" in singular
    frozen = [_drive(cell) for cell in FROZEN_CELLS]
    assert frozen[4][3] == "non_finite" and len(frozen[4][1]) == 601
    assert frozen[2][2][:, 7].max() > 0                            # near_singular_steps: the damped inverse ran
    assert np.abs(frozen[3][1]).max() == pytest.approx(0.8)          # the torque limit scaled it
    kanayama = [_drive(cell) for cell in KANAYAMA_CELLS]
    assert not np.all(np.isfinite(kanayama[4][1][-1]))
    assert np.abs(kanayama[3][1]).max() == pytest.approx(0.5)


@pytest.mark.parametrize("cells, steps", [(KANAYAMA_CELLS, 400), (FROZEN_CELLS, 400), (LEARNING_CELLS, 1300),
                                          (GRADIENT_CELLS, 600)],
                         ids=["kanayama", "reference", "learning", "learning_gradient"])
def test_a_cell_gives_the_same_bits_in_batches_of_1_7_and_64(cells, steps):
    records = [_drive(cell, steps) for cell in cells]
    seeds = [cell.seed for cell in cells]
    results = []
    for size in (1, 7, 64):
        chosen = [(3 + j) % len(cells) for j in range(size)]   # cell 3 first, then the others repeated
        batch = batch_of([cells[j].build() for j in chosen])
        batch.reset([seeds[j] for j in chosen])
        torques, signals, _ = _replay(batch, [records[j] for j in chosen])
        results.append((torques[:, 0], signals[:, 0]))
    for torques, signals in results[1:]:
        assert np.array_equal(torques, results[0][0], equal_nan=True)
        assert np.array_equal(signals, results[0][1], equal_nan=True)


class _RaisesAt:
    """A plug-in that raises at its third call."""

    name, tracking_offset, signal_sizes, fault = "flaky", 0.0, {"calls": 1}, None

    def reset(self, seed):
        self.calls = 0

    def __call__(self, t, sensed, reference):
        self.calls += 1
        if self.calls == 3:
            raise RuntimeError("flaky")
        return np.full(2, float(self.calls))

    def write_signals(self, out):
        out[0] = self.calls


class _Steady(_RaisesAt):
    def __call__(self, t, sensed, reference):
        self.calls += 1
        return np.full(2, float(self.calls))


def test_per_cell_batch_fails_only_the_cell_that_raised():
    batch = PerCellBatch([_Steady(), _RaisesAt(), _Steady()])
    batch.reset([0, 1, 2])
    sensed, reference = BatchSensed.zeros(3), BatchReference(*(np.zeros((3, 2)) for _ in range(3)))
    out = np.zeros((3, 1))
    for _ in range(5):
        torque = batch(0.0, sensed, reference)
        batch.write_signals(out)
    assert isinstance(batch.errors[1], RuntimeError)
    assert "in __call__" in "".join(traceback.format_exception(batch.errors[1]))   # the runner's traceback
    assert batch.errors[0] is None and batch.errors[2] is None
    assert list(batch.active) == [True, False, True]
    assert np.array_equal(torque, [[5.0, 5.0], [0.0, 0.0], [5.0, 5.0]])
    assert np.array_equal(out[:, 0], [5.0, np.nan, 5.0], equal_nan=True)   # its row of the failed step: NaN


@pytest.mark.parametrize("cells", [LEARNING_CELLS, DIRECT_CELLS], ids=["learning", "learning_direct"])
def test_least_squares_learning_cells_equal_the_per_robot_controllers_bit_for_bit(cells):
    records = [_drive(cell, LEARNING_STEPS) for cell in cells]
    batch = batch_of([cell.build() for cell in cells])
    assert isinstance(batch, LearningIrlDoBatch)
    batch.reset([cell.seed for cell in cells])
    _assert_cells_equal(records, *_replay(batch, records))


def test_the_learning_mix_evaluates_accepts_rejects_hands_over_and_falls_back():
    """What the mix above goes through (else its equality proves less)."""
    records = [_drive(cell, LEARNING_STEPS) for cell in LEARNING_CELLS]
    i = 8 + 2 * 10 + 11                       # critic_conditioning, gate, evaluations, mode, hand-over, fall-backs
    last = np.array([rows[-1, i:i + 8] for _, _, rows, _ in records])
    assert last[:, 3].max() > 0 and last[:, 4].min() > 0            # accepted and rejected evaluations
    assert last[0, 5] == 1 and 5.0 < last[0, 6] < 6.0                # cell 0 handed over
    assert records[4][3] == "non_finite" and last[4, 5] == 2 and last[4, 7] == 1   # cell 4 fell back at its NaN


@pytest.mark.parametrize("cells", [GRADIENT_CELLS, PAPER_CELLS, COMPLETED_CELLS],
                         ids=["learning_gradient", "paper", "completed"])
def test_gradient_law_cells_equal_the_per_robot_controllers_bit_for_bit(cells):
    records = [_drive(cell, 1500) for cell in cells]
    k = (records[0][2].shape[1] - 19) // 2
    moved = [not np.array_equal(rows[-1, 8:8 + 2 * k], rows[0, 8:8 + 2 * k]) for _, _, rows, _ in records]
    assert all(moved)                                              # the laws moved the weights in every cell
    batch = batch_of([cell.build() for cell in cells])
    assert isinstance(batch, LearningIrlDoBatch)
    batch.reset([cell.seed for cell in cells])
    _assert_cells_equal(records, *_replay(batch, records))


def test_value_iteration_cells_equal_the_per_robot_controllers_bit_for_bit():
    settings = replace(LEARNING, improvement="value_iteration")
    cells = [Cell(lambda: IrlDoController(BASE, settings), seed=3, pose=(0.0, -0.5, 0.0)),
             Cell(lambda: IrlDoController(_model(1.1), replace(settings, value_iteration_step=0.3)), seed=4),
             Cell(lambda: IrlDoController(BASE, settings), seed=3, pose=(0.0, -0.5, 0.0), nan_at=4500)]
    records = [_drive(cell, 5000) for cell in cells]
    i = 8 + 2 * 10 + 11
    assert max(rows[-1, i + 3] for _, _, rows, _ in records) > 0        # accepted value-iteration steps
    batch = batch_of([cell.build() for cell in cells])
    assert isinstance(batch, LearningIrlDoBatch)
    batch.reset([cell.seed for cell in cells])
    _assert_cells_equal(records, *_replay(batch, records))


def test_a_polynomial_basis_runs_per_cell():
    from controllers.basis import PolynomialBasis
    from controllers.irl import IRLActorCritic
    from controllers.batch_irl import batch_learner_problem
    learner = IRLActorCritic(PolynomialBasis.of_degrees(2, (2, 4)), lambda x: np.ones((2, 1)), np.eye(2), 1.0, 0.1,
                             1.0, 1.0, np.ones(8))
    assert "polynomial" in batch_learner_problem(learner)


def test_batch_keys_separate_structure_and_ignore_numbers():
    a, b = reference_controller(BASE, REFERENCE), reference_controller(_model(1.5), replace(
        REFERENCE, look_ahead=0.2, observer_gain=10.0, torque_limit=1.0))
    assert batch_key(a) == batch_key(b)
    assert batch_key(a) != batch_key(reference_controller(BASE, replace(REFERENCE, observer_model="known_terms")))
    assert batch_key(KanayamaController(BASE)) == batch_key(KanayamaController(_model(2.0), k_x=9.0))
    with pytest.raises(ValueError, match="one batch key"):
        batch_of([a, KanayamaController(BASE)])


def test_a_singular_system_in_one_cell_refuses_that_cells_evaluation_only():
    from controllers.batch_irl import _lowest_eigenvalue, _solve_or_nan
    matrices = np.stack([np.eye(3), np.zeros((3, 3)), 2 * np.eye(3)])
    solved = _solve_or_nan(matrices, np.ones((3, 3, 1)))
    assert np.array_equal(solved[0], np.ones((3, 1))) and np.all(np.isnan(solved[1]))
    assert np.array_equal(solved[2], np.full((3, 1), 0.5))
    lowest = _lowest_eigenvalue(np.stack([np.eye(2), np.full((2, 2), np.inf)]))
    assert lowest[0] == 1.0 and not lowest[1] > 0.0


@pytest.mark.parametrize("options", [dict(critic_integrator="euler"), dict(probe_correction=False),
                                     dict(bellman_form="printed", actor_law="paper_31", actor_drive=3.0)],
                         ids=["euler", "no_probe_correction", "printed_paper_31"])
def test_the_library_learner_options_no_preset_reaches_batch_bit_for_bit(options):
    """``BatchGradientLearner`` on a linear 4-state system, options IrlDoSettings does not expose."""
    from controllers.basis import full_error_basis
    from controllers.batch_irl import batch_learner
    from controllers.irl import IRLActorCritic
    from controllers.probing import MultiSineProbe

    a = np.array([[-1.0, 0.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.5, 0.0, -0.2, 0.3], [0.0, 0.4, -0.3, -0.1]])
    gains = (1.0, 2.5, 0.7)

    def learner(i):
        g = np.zeros((4, 2))
        g[2:] = [[1.0 + 0.1 * i, 0.2], [0.0, 0.8]]
        return IRLActorCritic(full_error_basis(), lambda x: g, (1.0 + i) * np.eye(4), 0.5 + i, 0.05,
                              50.0 * gains[i], 2.0 * gains[i], np.ones(10),
                              probe=MultiSineProbe(2, 0.3, seed=i), **options)

    learners = [learner(i) for i in range(3)]
    for i, single in enumerate(learners):
        single.reset(seed=i)
    inputs = [learner(i) for i in range(3)]              # per-robot twins to drive, one per cell
    states, commands, weights = [], [], []
    for i, single in enumerate(inputs):
        single.reset(seed=i)
        x = np.array([0.5, -0.3, 0.2, 0.1]) * (1 + i)
        g = single._input_matrix_fn(x)
        path, out, w = [], [], []
        u_applied = None
        for k in range(600):
            u = single.update(x, u_applied, None if k == 0 else 1e-3).copy()
            path.append((x.copy(), g.copy(), None if u_applied is None else u_applied.copy()))
            out.append(u)
            w.append(single.weights.copy())
            u_applied = np.clip(u, -2.0, 2.0)
            x = x + 1e-3 * (a @ x + g @ u_applied)
        states.append(path), commands.append(out), weights.append(w)
    batch = batch_learner(learners)
    batch.reset()
    for k in range(600):
        x = np.array([states[i][k][0] for i in range(3)])
        g = np.array([states[i][k][1] for i in range(3)])
        u = None if k == 0 else np.array([states[i][k][2] for i in range(3)])
        command = batch.advance(x, g, u, None if k == 0 else 1e-3)
        assert np.array_equal(command, [commands[i][k] for i in range(3)]), f"step {k}"
        assert np.array_equal(batch.weights, [weights[i][k] for i in range(3)]), f"step {k}"
    assert not np.array_equal(weights[0][-1], weights[0][0])


# The kernels of controllers.compiled against the numpy paths: each batch built twice, once inside
# numpy_only(), fed the same inputs; every output and every piece of state a later step reads is ==.
needs_numba = pytest.mark.skipif(not compiled.AVAILABLE or not compiled.active(),
                                 reason="extra [jit] (numba) not installed or WMR_MJ_JIT=0")


def _built_twice(build):
    """``build()`` with the kernels and inside ``numpy_only()``."""
    with_kernels = build()
    with compiled.numpy_only():
        numpy_path = build()
    return with_kernels, numpy_path


def _batch_state(batch) -> dict:
    """What a batch controller carries from one call to the next, by name."""
    if isinstance(batch, KanayamaBatch):
        history = batch._history if batch._kernel is not None else np.vstack(
            (batch._previous_command, batch._previous_rate, batch._heading_ref))
        return {"signals": batch._signals, "torque": batch.torque, "saturated": batch._saturated,
                "history": history}
    layer = batch.layer
    return {"values": layer.values, "kappa_det": layer.kappa_det, "near": layer.near_singular_steps,
            "singular": layer.singular, "last_inverse": layer._inv, "outputs": batch._outputs,
            "eta": batch._eta, "carried": batch._carried, "compensation": batch._compensation,
            "input_pair": batch._input_pair, "held": batch._held, "torque": batch.torque}


@needs_numba
@pytest.mark.parametrize("cells", [KANAYAMA_CELLS, FROZEN_CELLS, SINGULAR_CELLS, KNOWN_CELLS, NO_OBSERVER,
                                   GRADIENT_CELLS, PAPER_CELLS],
                         ids=["kanayama", "reference", "paper_singular", "known_terms", "no_observer",
                              "learning_gradient", "paper"])
def test_the_batch_controllers_kernels_give_their_numpy_paths_bits(cells):
    records = [_drive(cell) for cell in cells]
    runs = []
    for batch in _built_twice(lambda: batch_of([cell.build() for cell in cells])):
        batch.reset([cell.seed for cell in cells])
        kernels = batch._kernel if isinstance(batch, KanayamaBatch) else batch.layer._kernel
        runs.append((kernels is not None, *_replay(batch, records), _batch_state(batch)))
    (on, torques, signals, faults, state), (off, *numpy_path) = runs
    assert on and not off
    assert np.array_equal(torques, numpy_path[0], equal_nan=True)
    assert np.array_equal(signals, numpy_path[1], equal_nan=True)
    assert faults == numpy_path[2]
    for name, value in state.items():
        assert np.array_equal(value, numpy_path[3][name], equal_nan=True), name


def _layer_inputs(rng, n: int):
    """Random samples with every fourth cell on or near the singular line (e1 + L = 0: the target
    across the axle from M), one exactly on it, one NaN."""
    pose = np.column_stack((rng.normal(0, 1, n), rng.normal(0, 1, n), rng.uniform(-4, 4, n)))
    c, s = np.cos(pose[:, 2]), np.sin(pose[:, 2])
    across, along = rng.normal(0, 0.5, n), rng.normal(0, 0.5, n)
    along[::4] = rng.choice([0.0, 1e-9, 1e-5, 1e-3, -2e-3], size=len(along[::4]))
    ref_position = pose[:, :2] + np.column_stack((c * along - s * across, s * along + c * across))
    inputs = [pose, rng.normal(0, 1, (n, 3)), rng.normal(0, 8, (n, 2)), ref_position, rng.normal(0, 1, (n, 2))]
    inputs[0][n - 1, 0] = np.nan
    return inputs


@needs_numba
@pytest.mark.parametrize("singularity", ["damped", "none"])
@pytest.mark.parametrize("velocity_source", ["pose", "wheels"])
def test_the_tracking_layer_kernel_gives_the_numpy_bits_on_and_near_the_singular_line(singularity, velocity_source):
    rng = np.random.default_rng(7)
    n = 101
    models = [_model(scale) for scale in (0.7, 1.0, 1.6)]
    layers = [TrackingLayer(models[i % 3], look_ahead=(0.0, 0.1, 0.3)[i % 3], lam=1.0 + 0.5 * (i % 4),
                            det_threshold=(2e-3, 5e-3)[i % 2], damping=(1e-4, 3e-4)[i % 2],
                            singularity=singularity, velocity_source=velocity_source) for i in range(n)]
    with_kernels, numpy_path = _built_twice(lambda: BatchTrackingLayer(layers))
    assert with_kernels._kernel is not None and numpy_path._kernel is None
    for step in range(4):   # the plain inverse's singular cells keep the inverse of the steps before
        inputs = _layer_inputs(rng, n)
        acceleration = rng.normal(0, 1, (n, 2))
        with np.errstate(all="ignore"):
            for layer in (with_kernels, numpy_path):
                layer.update(*inputs)
            disturbance = [layer.model_disturbance_of(acceleration) for layer in (with_kernels, numpy_path)]
        for name in ("values", "kappa_det", "near_singular_steps", "singular", "_inv"):
            assert np.array_equal(getattr(with_kernels, name), getattr(numpy_path, name), equal_nan=True), (step, name)
        assert np.array_equal(*disturbance, equal_nan=True), step
    assert np.count_nonzero(numpy_path.near_singular_steps) > n // 8           # the near-singular rows ran
    assert np.count_nonzero(~np.isfinite(numpy_path.values[:, :-1])) == 0 or singularity == "none"
    if singularity == "none":
        assert np.count_nonzero(numpy_path.singular) > n // 8
