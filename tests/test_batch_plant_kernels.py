"""The compiled step of the analytic batch plants (``controllers.compiled``) equals their numpy path bit for bit,
and a single ``AnalyticPlant`` on the kernel its scalar path: each plant built once normally and once inside
``compiled.numpy_only()``, driven alike."""
from __future__ import annotations

import contextlib

import numpy as np
import pytest

from controllers import compiled, cpython_hypot
from test_analytic_batch import drive, friction_plant, varied_plant
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.analytic_batch import AnalyticBatchPlant
from wmr_mj.plants.cells import PlantCells
from wmr_mj.plants.friction import FrictionPlant
from wmr_mj.plants.friction_batch import FrictionBatchPlant
from wmr_mj.plants.payload import PayloadSchedule
from wmr_mj.plants.slip import PrescribedSlip, RateProfile

# WMR_MJ_JIT=0 (or no numba) leaves nothing to compare; CI requires the extra (test_compiled)
kernels_on = pytest.mark.skipif(not compiled.active(), reason="kernels off: WMR_MJ_JIT=0 or numba not installed")


def both_paths(make, n: int, steps: int, stop: dict[int, int], seed: int, scale: float = 1.0):
    """(kernel run, numpy run) of the batch plant ``make()``: observation values and times after each step."""
    rng = np.random.default_rng(seed)
    poses = rng.normal(scale=scale, size=(n, 3))
    torques = rng.uniform(-7.0, 7.0, size=(steps, n, 2))
    compiled_plant = make()
    with compiled.numpy_only():
        reference = make()
    assert compiled_plant._kernel is not None and reference._kernel is None
    return drive(compiled_plant, poses, torques, stop), drive(reference, poses, torques, stop)


@kernels_on
def test_the_analytic_batch_kernel_is_its_numpy_path_bit_for_bit():
    n = 12  # derived and printed, slopes, limits 5, 3 and inf under torques of +-7, disturbances, payloads
    kernel, numpy_path = both_paths(lambda: AnalyticBatchPlant([varied_plant(k) for k in range(n)]), n, 800,
                                    {1: 300, 6: 610}, seed=7)
    for k, (a, b) in enumerate(zip(kernel, numpy_path)):
        assert np.array_equal(a, b, equal_nan=True), k
    final = kernel[-1]
    assert np.any(np.abs(final[:, 10:12]) == 3.0) and np.any(np.abs(final[:, 10:12]) > 5.0)  # saturated and not
    assert np.any(final[:, 19:21] != 0.0)  # disturbed
    assert np.array_equal(kernel[301][1], kernel[-1][1], equal_nan=True)  # a stopped cell stays


def friction_cell(k: int, load_transfer: bool):
    plant = friction_plant(k)
    core = plant.plant if isinstance(plant, PayloadSchedule) else plant
    if load_transfer:
        return plant
    cell = FrictionPlant(terrain=core.terrain, torque_limit=core.torque_limit, input_disturbance=core._disturbance,
                         creep_speed=core.creep_speed, load_transfer=False)
    return PayloadSchedule(cell, plant.payload) if isinstance(plant, PayloadSchedule) else cell


@kernels_on
@pytest.mark.skipif(not cpython_hypot.MATCHES_THIS_PYTHON, reason="the friction kernel needs CPython 3.10-3.11's hypot")
@pytest.mark.parametrize("load_transfer", [True, False])
def test_the_friction_batch_kernel_is_its_numpy_path_bit_for_bit(load_transfer):
    n = 10  # patches, slopes, creep speeds, limits 5, 2 and inf, disturbances, payloads
    kernel, numpy_path = both_paths(lambda: FrictionBatchPlant([friction_cell(k, load_transfer) for k in range(n)]),
                                    n, 600, {3: 250, 8: 40}, seed=8, scale=0.3)
    for k, (a, b) in enumerate(zip(kernel, numpy_path)):
        assert np.array_equal(a, b, equal_nan=True), k
    final = kernel[-1]
    assert np.any(np.abs(final[:, 12:15]) > 1e-4)  # the wheels slide
    assert np.any(np.abs(final[:, 10:12]) == 2.0) and np.any(final[:, 19:21] != 0.0)
    assert (len({tuple(row) for row in final[:, 15:17].tolist()}) > 2) == load_transfer  # loads move, or static
    assert np.array_equal(kernel[41][8], kernel[-1][8], equal_nan=True)


@kernels_on
def test_a_single_analytic_plant_on_the_kernel_is_its_scalar_path():
    n = 12  # AnalyticPlant.step of a plant without slip source takes the kernel too (a batch of one)
    runs = []
    for numpy_only in (False, True):
        with compiled.numpy_only() if numpy_only else contextlib.nullcontext():
            plants = [varied_plant(k) for k in range(n)]
        cores = [p.plant if isinstance(p, PayloadSchedule) else p for p in plants]
        assert all((c._kernel is None) == numpy_only for c in cores)
        rng = np.random.default_rng(9)
        runs.append(drive(PlantCells(plants), rng.normal(size=(n, 3)), rng.uniform(-7.0, 7.0, size=(700, n, 2)),
                          {4: 200}))
    # equal as numbers (``==``): the kernel leaves out the slip terms, which can change the sign of a zero
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(*runs))
    assert AnalyticPlant(slip=PrescribedSlip(right=RateProfile(mean=0.01)))._kernel is None  # slip: the scalar path
