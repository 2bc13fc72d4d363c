"""The compiled observation of the MuJoCo batch plant (wmr_mj/plants/mujoco_batch_kernel.py) is its numpy
code bit for bit, and so each cell's ``MujocoPlant`` alone: under hard and capped slip, tips, on an
inclined floor, on friction patches, with a payload's arrival and with cells that stop apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controllers import compiled
from wmr_mj.disturbances import ConstantDisturbance, PaperSinusoid
from wmr_mj.params import disc_wheels
from wmr_mj.plants.base import HOPPING, TIPPING
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.mujoco_batch import MujocoBatchPlant
from wmr_mj.plants.mujoco_batch_kernel import _maximum, _minimum
from wmr_mj.plants.payload import Payload
from wmr_mj.plants.terrain import FrictionPatch, Slope, Terrain

LIMIT = 10.0  # [N m]
HOLD = 200  # steps each random torque pair is held


def _numpy_twins(a, b, out):
    for i in range(a.shape[0]):
        out[0, i] = _minimum(a[i], b[i])
        out[1, i] = _maximum(a[i], b[i])
        out[2, i] = math.atan2(a[i], b[i])
        out[3, i] = math.asin(_maximum(-1.0, _minimum(1.0, b[i])))
        out[4, i] = np.rint(a[i])
        out[5, i] = math.sqrt(abs(a[i]))
        out[6, i] = math.cos(a[i])
        out[7, i] = math.sin(a[i])


_TWINS = compiled.kernel(_numpy_twins)


@pytest.mark.skipif(_TWINS is None, reason="extra [jit] (numba) not installed")
def test_the_kernel_s_scalar_math_is_numpy_s_ufuncs_bit_for_bit():
    rng = np.random.default_rng(7)
    special = np.array([0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 1.5, 2.5, -2.5, np.nan, np.inf, -np.inf])
    a = np.concatenate([rng.normal(size=100_000) * 10.0, np.repeat(special, special.size)])
    b = np.concatenate([rng.uniform(-1.2, 1.2, 100_000), np.tile(special, special.size)])
    out = np.empty((8, a.size))
    with np.errstate(all="ignore"):
        _TWINS(a, b, out)
        expected = [np.minimum(a, b), np.maximum(a, b), np.arctan2(a, b),
                    np.arcsin(np.maximum(-np.ones_like(b), np.minimum(np.ones_like(b), b))), np.rint(a),
                    np.sqrt(np.abs(a)), np.cos(a), np.sin(a)]
    for row, want in zip(out, expected):
        assert np.array_equal(row.view(np.int64), want.view(np.int64))  # the bits: zeros' and NaNs' signs too


# Per cell: two share a disturbance (one call for both), one has its own, the fourth none
DISTURBANCES = (PaperSinusoid(bias=1.0, amplitude=1.0, frequency=0.2), PaperSinusoid(bias=1.0, amplitude=1.0, frequency=0.2),
                ConstantDisturbance(value=(-0.5, 0.25)), None)


def _cells(terrain_of, count: int, params=None) -> list[MujocoPlant]:
    return [MujocoPlant(terrain_of(k), torque_limit=LIMIT, input_disturbance=DISTURBANCES[k % 4],
                        **({} if params is None else {"params": params})) for k in range(count)]


def _torques(seed: int, steps: int, n: int) -> np.ndarray:
    """Random pairs held 0.2 s, up to 1.5x the limit (saturated by the plant), (steps, n, 2)."""
    draws = np.random.default_rng(seed).uniform(-1.5 * LIMIT, 1.5 * LIMIT, (steps // HOLD + 1, n, 2))
    return np.repeat(draws, HOLD, axis=0)[:steps]


def _outputs(plant: MujocoBatchPlant) -> dict[str, np.ndarray]:
    ground = {"ground": plant._ground.copy()} if plant._has_patches else {}
    return {"values": plant.observations.values.copy(), "roll": np.array(plant.roll_moment),
            "lifting": np.array(plant.lifting_moments), "rotation": np.array(plant.rotation_moments),
            "thresholds": np.array(plant.tipping_thresholds), "rise_rate": np.array(plant._previous_rise_rate),
            "rebounding": np.array(plant.rebounding), "tipping": np.array(plant._tipping),
            "capped": np.array(plant._capped), "theta": np.array(plant._theta),
            "last_tip_moment": np.array(plant._last_tip_moment), "last_tip_landing": np.array(plant._last_tip_landing),
            "last_caster_off": np.array(plant._last_caster_off), "surface": plant._surface.copy(),
            "ctrl": plant._ctrl.copy(), "applied": plant._qfrc.copy(), "tau_d": plant._tau_d.copy(), "friction": plant._friction.copy(), "steps": plant._steps.copy(), **ground}


def _run_both(make_cells, steps: int, seed: int, ends=None, payloads=None, drop: float = 0.0):
    """Steps a batch plant with kernels (as chosen) and one in ``numpy_only`` with the same torques, and the
    cells' own plants alone; asserts every output equal at every step. ``ends``: the step each cell stops
    at; ``drop``: the height [m] each robot is lifted by after its reset."""
    compiled_plant = MujocoBatchPlant(make_cells(), payloads)
    with compiled.numpy_only():
        numpy_plant = MujocoBatchPlant(make_cells(), payloads)
    assert (compiled_plant._observe_kernel is not None) == compiled.active()
    assert numpy_plant._observe_kernel is None
    n = compiled_plant.n
    alone = make_cells()
    ends = np.full(n, steps) if ends is None else np.asarray(ends)
    poses = np.array([[0.1 * k, -0.05 * k, 0.3 * k] for k in range(n)])
    for batch in (compiled_plant, numpy_plant):
        batch.reset(poses)
        batch._qpos[:, 2] += drop
    for plant, pose in zip(alone, poses):
        plant.reset(pose)
        plant.data.qpos[2] += drop
    seen = {"lift": [], "capped": 0}
    for step, torque in enumerate(_torques(seed, steps, n)):
        ids = np.flatnonzero(ends > step)
        for i in ids.tolist():
            payload = (payloads or [None] * n)[i]
            if payload is not None and step == int(math.ceil(payload.time / alone[i].dt - 1e-9)):
                alone[i].add_payload(payload)
            alone[i].step(torque[i])
        compiled_plant.step(torque, ids)
        numpy_plant.step(torque, ids)
        a, b = _outputs(compiled_plant), _outputs(numpy_plant)
        for name in a:
            assert np.array_equal(a[name], b[name], equal_nan=True), (name, step)
        for i in ids.tolist():
            assert np.array_equal(a["values"][i], alone[i].observation.values, equal_nan=True), (i, step)
        seen["lift"].append(a["values"][:, 23:25].copy())
        seen["capped"] += int(np.count_nonzero(a["capped"]))
    return compiled_plant, np.array(seen["lift"]), seen["capped"]


def test_hard_and_capped_slip_tips_and_a_payload_on_level_ground():
    # friction 0.2 slides hard (the capped friction reference on most steps); Table 1's wheels at
    # friction 1 under these torques roll onto one wheel (benchmarks/contact_study.py's stress runs)
    frictions = (0.2, 1.0, 0.5, 1.0)
    terrain = lambda k: Terrain(floor_friction=frictions[k], wheel_friction=(frictions[k], 0.9 * frictions[k]))
    payloads = [None, Payload(mass=3.0, time=0.3), None, None]
    plant, lifts, capped = _run_both(lambda: _cells(terrain, 4), 1600, seed=5, payloads=payloads,
                                     ends=[1600, 1600, 1200, 1600])
    assert capped > 500
    assert np.count_nonzero(plant.tipping_thresholds != plant._tipping_moment[:, None]) > 0  # C's heave in it
    assert np.count_nonzero(lifts == TIPPING) > 10
    assert len(plant._shared_disturbance) == 2 and np.all(plant._tau_d[3] == 0.0) and np.all(plant._tau_d[:3] != 0.0)


def test_a_dropped_disc_wheel_robot_hops_on_the_kernel_as_alone():
    terrain = lambda k: Terrain(floor_friction=0.8, wheel_friction=(0.8, 0.8))

    _, lifts, _ = _run_both(lambda: _cells(terrain, 2, disc_wheels()), 400, seed=1, drop=0.002)
    assert np.count_nonzero(lifts == HOPPING) > 0


def test_an_inclined_floor_and_friction_patches_on_the_kernel_as_alone():
    slope = Slope(angle=0.08, downhill_heading=0.6)
    patches = (FrictionPatch(x_range=(-0.3, 0.4), y_range=(-1.0, 1.0), friction=0.1),)
    terrain = lambda k: Terrain(floor_friction=1.0 - 0.1 * k, wheel_friction=(1.0, 1.0), patches=patches, slope=slope)
    plant, _, capped = _run_both(lambda: _cells(terrain, 3), 800, seed=9, ends=[800, 500, 800])
    assert plant._inclined and plant._has_patches
    assert capped > 0


def test_a_cell_whose_state_mujoco_reset_reports_no_pose_on_the_kernel_as_in_numpy():
    terrain = lambda k: Terrain()
    plants = [MujocoBatchPlant(_cells(terrain, 3))]
    with compiled.numpy_only():
        plants.append(MujocoBatchPlant(_cells(terrain, 3)))
    for plant in plants:
        plant.reset(np.zeros((3, 3)))
        plant.step(np.ones((3, 2)), np.arange(3))
        before = plant._resets.copy()
        before[1] -= 1  # as if MuJoCo had reset cell 1's state in the step just observed
        plant._observe(plant._contact, before)
    for plant in plants:
        values = plant.observations.values
        assert np.all(np.isnan(values[1, 0:3])) and np.all(np.isfinite(values[[0, 2], 0:3]))
    assert np.array_equal(plants[0].observations.values, plants[1].observations.values, equal_nan=True)
