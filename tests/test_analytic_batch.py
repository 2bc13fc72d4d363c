"""The analytic plants over a batch of cells (``wmr_mj.plants.analytic_batch``, ``friction_batch``, issue 20):
each cell is its ``AnalyticPlant`` or ``FrictionPlant`` bit for bit, in any batch, and the batched runs of
shipped analytic scenarios are their single runs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers.wmr.tracking import LumpedInputDisturbance
from test_batch import mixed, outcome_differences
from wmr_mj.compose import build
from wmr_mj.disturbances import PaperSinusoid, SeededNoise, StepDisturbance
from wmr_mj.params import RobotParams
from wmr_mj.plants import analytic_batch, friction_batch
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.analytic_batch import AnalyticBatchPlant
from wmr_mj.plants.batching import batch_plant
from wmr_mj.plants.cells import PlantCells
from wmr_mj.plants.friction import FrictionPlant
from wmr_mj.plants.friction_batch import FrictionBatchPlant
from wmr_mj.plants.payload import Payload, PayloadSchedule
from wmr_mj.plants.slip import PrescribedSlip, RateProfile
from wmr_mj.plants.terrain import FrictionPatch, Slope, Terrain
from wmr_mj.run.experiment import run_batch, run_scenario
from wmr_mj.scenario.definition import load


def varied_plant(k: int):
    """Cell ``k`` of a batch whose cells differ in every field the batch plant takes per cell."""
    disturbance = [None, PaperSinusoid(bias=0.2 * k), SeededNoise(seed=k, duration=2.0),
                   StepDisturbance((0.5, -0.3), 0.4 + 0.01 * k)][k % 4]
    plant = AnalyticPlant(params=RobotParams(m_platform=36.0 + k), variant=("derived", "printed")[k % 2],
                          torque_limit=(5.0, 3.0, math.inf)[k % 3], input_disturbance=disturbance,
                          slope=Slope(0.04 * (k % 3), 0.5 * k))
    if k % 5 == 2:
        return PayloadSchedule(plant, Payload(mass=3.0 + k, time=0.1 * k, position=(0.1, 0.0), yaw_inertia=0.2))
    return plant


def drive(plant, poses: np.ndarray, torques: np.ndarray, stop: dict[int, int]) -> list[np.ndarray]:
    """The observation values and times after each step of ``torques`` (steps, N, 2); cell i is stepped
    until step ``stop.get(i)`` (the batch runner's ended cells), then left alone."""
    n = len(poses)
    rows = [np.concatenate([plant.reset(poses).copy(), np.zeros((n, 1))], axis=1)]
    for k, torque in enumerate(torques):
        ids = np.array([i for i in range(n) if k < stop.get(i, len(torques))])
        plant.step(torque, ids)
        times = [[cell.sensed.time] for cell in plant.observations.cells]
        rows.append(np.concatenate([plant.observations.values.copy(), times], axis=1))
    return rows


def test_each_cell_of_the_batch_plant_is_its_analytic_plant_bit_for_bit():
    n, steps = 11, 900
    rng = np.random.default_rng(3)
    poses = rng.normal(size=(n, 3))
    torques = rng.uniform(-7.0, 7.0, size=(steps, n, 2))
    stop = {1: 300, 6: 610}
    alone = drive(PlantCells([varied_plant(k) for k in range(n)]), poses, torques, stop)
    batch = AnalyticBatchPlant([varied_plant(k) for k in range(n)])
    together = drive(batch, poses, torques, stop)
    for k, (a, b) in enumerate(zip(alone, together)):
        assert np.array_equal(a, b, equal_nan=True), k
    # the cells differ, the payload came and the stopped cells stayed where they stopped
    final = together[-1]
    assert len({tuple(row) for row in final[:, :10].tolist()}) == n
    assert batch.cells[2].params.m_platform > 38.0
    assert np.array_equal(together[301][1], together[-1][1], equal_nan=True)
    # a reset starts over: the same run again, without the payloads until their time
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(together, drive(batch, poses, torques, stop)))


def test_a_cell_is_the_same_in_batches_of_1_7_and_64():
    steps = 400
    rng = np.random.default_rng(4)
    poses = rng.normal(size=(64, 3))
    torques = rng.uniform(-6.0, 6.0, size=(steps, 64, 2))
    runs = {size: drive(AnalyticBatchPlant([varied_plant(k) for k in range(size)]), poses[:size], torques[:, :size], {})
            for size in (1, 7, 64)}
    for size in (7, 64):
        assert all(np.array_equal(a[0], b[0], equal_nan=True) for a, b in zip(runs[1], runs[size])), size
    assert not np.array_equal(runs[64][-1][0], runs[64][-1][5])


def test_the_lumped_disturbance_reads_its_cell_of_the_batch():
    scenario = load("lumped_disturbance", {"duration": 0.5, "plants": ["analytic"], "expect": {}})
    plants = [build.plant(scenario, "analytic") for _ in range(3)]
    assert isinstance(plants[0]._disturbance, LumpedInputDisturbance)
    poses = np.array([scenario.initial_pose, [0.0, 0.1, 0.3], [0.2, 0.0, -0.4]])
    torques = np.random.default_rng(5).uniform(-4.0, 4.0, size=(300, 3, 2))
    alone = drive(PlantCells([build.plant(scenario, "analytic") for _ in range(3)]), poses, torques, {})
    together = drive(AnalyticBatchPlant(plants), poses, torques, {})
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(alone, together))
    assert np.any(together[-1][:, 19:21] != together[-1][0, 19:21])  # each cell its own tau_d


def test_batch_plant_takes_the_analytic_cells_it_vectorises_and_leaves_the_others_to_plant_cells():
    analytic = [AnalyticPlant() for _ in range(analytic_batch.VECTORISED_FROM)]
    assert isinstance(batch_plant(analytic), AnalyticBatchPlant)
    assert isinstance(batch_plant(analytic[:-1]), PlantCells)  # too few to pay
    slipping = AnalyticPlant(slip=PrescribedSlip(right=RateProfile(mean=0.01)))
    for other in (slipping, FrictionPlant()):
        assert isinstance(batch_plant(analytic + [other]), PlantCells)
    for other in (slipping, FrictionPlant(), AnalyticPlant(dt=0.002)):
        with pytest.raises(ValueError, match="plants: expected AnalyticPlant cells"):
            AnalyticBatchPlant(analytic + [other])
    with pytest.raises(ValueError, match="plants: expected at least one plant"):
        AnalyticBatchPlant([])
    with pytest.raises(ValueError, match=r"AnalyticBatchPlant.reset: pose = .*expected finite"):
        AnalyticBatchPlant(analytic).reset(np.full((len(analytic), 3), np.nan))


@pytest.mark.parametrize("name, overrides", [("circle", {}), ("payload_step", {"payload.time": 0.5}),
                                             ("lumped_disturbance", {}), ("baseline_curve", {}), ("paper_curve", {})])
def test_a_shipped_analytic_scenario_in_a_batch_of_7_is_its_single_run(name, overrides, monkeypatch):
    monkeypatch.setattr(analytic_batch, "VECTORISED_FROM", 1)  # run_batch's choice below 8 cells is PlantCells
    chosen = []
    monkeypatch.setattr(analytic_batch, "AnalyticBatchPlant", lambda plants: chosen.append(len(plants))
                        or AnalyticBatchPlant(plants))
    cells = mixed(name, 7, duration=1.5, expect={}, plants=["analytic"], **overrides)
    batched = run_batch(cells)
    assert chosen == [7]
    for cell, outcome in zip(cells[:3], batched):
        assert outcome_differences(run_scenario(cell), outcome) == []
    assert outcome.results["analytic"].status == "completed"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle", "figure_eight", "payload_step", "lumped_disturbance", "model_mismatch",
                                  "baseline_curve", "paper_curve", "paper_curve_learning_frozen", "odometry_curve"])
def test_a_shipped_analytic_scenario_whole_in_a_batch_of_7_gives_its_single_run(name, monkeypatch):
    monkeypatch.setattr(analytic_batch, "VECTORISED_FROM", 1)
    cells = mixed(name, 7, plants=["analytic"])
    batched = run_batch(cells)
    assert outcome_differences(run_scenario(cells[0]), batched[0]) == []


def friction_plant(k: int):
    """Cell ``k`` of a batch of friction-slip plants differing in terrain (patches), slope, creep, limit,
    disturbance and payload."""
    patches = [FrictionPatch((-0.5, 0.5), (-1.0, 1.0), 0.1), FrictionPatch((0.2, 3.0), (-0.3, 0.3), 0.3)][:k % 3]
    plant = FrictionPlant(
        terrain=Terrain(floor_friction=1.0 - 0.05 * k, wheel_friction=(1.0, 0.8 + 0.01 * k), patches=patches,
                        slope=Slope(0.05 * (k % 2), 0.3 * k)),
        torque_limit=(5.0, 2.0, math.inf)[k % 3], input_disturbance=PaperSinusoid(bias=0.1 * k) if k % 4 else None,
        creep_speed=0.01 + 0.002 * k)
    return PayloadSchedule(plant, Payload(mass=5.0, time=0.2 * k)) if k % 5 == 1 else plant


def test_each_cell_of_the_friction_batch_plant_is_its_friction_plant_bit_for_bit():
    n, steps = 9, 700
    rng = np.random.default_rng(6)
    poses = rng.normal(scale=0.3, size=(n, 3))
    torques = rng.uniform(-6.0, 6.0, size=(steps, n, 2))
    stop = {3: 250}
    alone = drive(PlantCells([friction_plant(k) for k in range(n)]), poses, torques, stop)
    together = drive(FrictionBatchPlant([friction_plant(k) for k in range(n)]), poses, torques, stop)
    for k, (a, b) in enumerate(zip(alone, together)):
        assert np.array_equal(a, b, equal_nan=True), k
    final = together[-1]
    assert len({tuple(row) for row in final[:, :17].tolist()}) == n
    assert np.any(np.abs(final[:, 12:15]) > 1e-4)  # the cells slip


def test_batch_plant_takes_friction_cells_from_its_own_size(monkeypatch):
    cells = [FrictionPlant() for _ in range(friction_batch.VECTORISED_FROM)]
    assert isinstance(batch_plant(cells), FrictionBatchPlant)
    assert isinstance(batch_plant(cells[:-1]), PlantCells)
    assert isinstance(batch_plant(cells + [AnalyticPlant()]), PlantCells)
    with pytest.raises(ValueError, match="plants: expected FrictionPlant cells"):
        FrictionBatchPlant(cells + [FrictionPlant(load_transfer=False)])


def test_a_shipped_friction_scenario_in_a_batch_of_7_is_its_single_run(monkeypatch):
    monkeypatch.setattr(friction_batch, "VECTORISED_FROM", 1)
    chosen = []
    monkeypatch.setattr(friction_batch, "FrictionBatchPlant", lambda plants: chosen.append(len(plants))
                        or FrictionBatchPlant(plants))
    cells = mixed("paper_curve_learning_ice_patch", 7, duration=1.0, expect={}, plants=["analytic"],
                  **{"terrain.patches[0].x_range": [0.0, 2.0]})
    batched = run_batch(cells)
    assert chosen == [7]
    for cell, outcome in zip(cells[:2], batched):
        assert outcome_differences(run_scenario(cell), outcome) == []
