"""The MuJoCo contact under hard sliding (issue 14): no eruption, Coulomb friction, capped reference.

Before the fix (linear soft-onset solimp, uncapped friction reference) the two stress runs below
erupted: 22.6 % and 25.9 % of wheel-steps airborne, normal-force peaks of 100x and 133x the static
wheel load (``benchmarks/contact_study.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_mj.plants.mujoco import SLIP_REFERENCE_CAP, MujocoPlant
from wmr_mj.plants.terrain import Terrain

STRESS_LIMIT = 10.0  # [N m]
HOLD = 200  # steps each random torque pair is held (0.2 s)


def stress_torques(seed: int, steps: int) -> np.ndarray:
    """The stress test's commands: uniform in +-10 N m, a new pair every 0.2 s."""
    draws = np.random.default_rng(seed).uniform(-STRESS_LIMIT, STRESS_LIMIT, (steps // HOLD, 2))
    return np.repeat(draws, HOLD, axis=0)


def plant_at(mu: float) -> MujocoPlant:
    return MujocoPlant(Terrain(floor_friction=mu, wheel_friction=(mu, mu)), torque_limit=STRESS_LIMIT)


@pytest.mark.parametrize("seed", [4, 9])
def test_stress_runs_that_erupted_stay_on_the_floor(seed):
    plant = plant_at(0.5)
    static = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
    normal, contact = [], []
    for torque in stress_torques(seed, 4000):
        obs = plant.step(torque)
        normal.append(obs.truth.normal_force.copy())
        contact.append(obs.truth.wheel_contact.copy())
    normal, contact = np.array(normal), np.array(contact)
    airborne = ((contact <= 0.0) | (normal <= 0.0)).mean()
    assert airborne <= 0.01
    assert normal.max() <= 5.0 * static


def test_sliding_friction_is_coulomb_and_along_the_slip():
    # Spin both wheels on ice: the contact slides far faster than the cap, so the friction rows see
    # the capped slip; the force must still be mu N, against the true slip direction.
    mu = 0.2
    plant = plant_at(mu)
    plant.reset(np.zeros(3))
    ratios, alignment = [], []
    for k in range(1500):
        torque = (8.0, 3.0) if k < 1000 else (-8.0, 6.0)
        before = plant.observation.truth
        slip, lateral = before.slip_longitudinal.copy(), before.slip_lateral
        theta = plant.observation.sensed.pose[2]
        obs = plant.step(torque)
        forces = plant.wheel_contact_forces()
        # contact frame rows: normal, tangent 1, tangent 2 (world); the same for every floor contact
        tangents = plant.data.contact[0].frame.reshape(3, 3)[1:, :2]
        heading, across = np.array([math.cos(theta), math.sin(theta)]), np.array([-math.sin(theta), math.cos(theta)])
        for wheel in range(2):
            velocity = slip[wheel] * heading + lateral * across
            if np.hypot(slip[wheel], lateral) > 2.0 * SLIP_REFERENCE_CAP and obs.truth.normal_force[wheel] > 1.0:
                tangent = forces[wheel, 1:] @ tangents  # friction on the wheel, floor plane
                ratios.append(np.hypot(*tangent) / forces[wheel, 0])
                alignment.append(float(tangent @ velocity) / (np.hypot(*tangent) * np.linalg.norm(velocity)))
    assert len(ratios) > 500
    assert np.abs(np.array(ratios) / mu - 1.0).max() < 0.02
    # The friction lies on the slip line (the capped reference keeps the slip's direction), with one
    # orientation throughout (the contact sensor reports the force on the floor: along the slip).
    alignment = np.array(alignment)
    assert np.min(alignment) > 0.999


def test_surface_velocity_only_while_faster_than_the_cap():
    plant = plant_at(0.05)
    plant.reset(np.zeros(3))
    wheels = [plant.model.geom(name).id for name in ("wheel_right", "wheel_left")]
    for _ in range(300):
        plant.step((5.0, 5.0))  # spins both wheels on ice
    assert np.all(np.abs(plant.observation.truth.slip_longitudinal) > SLIP_REFERENCE_CAP)
    assert np.all(np.linalg.norm(plant.model.geom_surfacevel[wheels, :3], axis=1) > 0.0)
    plant.reset(np.zeros(3))
    assert np.all(plant.model.geom_surfacevel[wheels] == 0.0)
