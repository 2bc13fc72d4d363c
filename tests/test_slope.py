"""A real slope (issue 14): MuJoCo's floor is an inclined plane, patches lie on it, poses are floor-frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.friction import FrictionPlant
from wmr_mj.plants.mujoco import MujocoPlant, floor_rotation
from wmr_mj.plants.terrain import FrictionPatch, Slope, Terrain

SLOPE = Slope(angle=0.1, downhill_heading=0.7)


def rotation_matrix(q) -> np.ndarray:
    """The rotation matrix of the unit quaternion q = (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rolled(plant, seconds: float = 1.0) -> np.ndarray:
    """Displacement of M [m] from rest at the origin, heading 0.3 rad, under zero torque."""
    plant.reset([0.0, 0.0, 0.3])
    for _ in range(round(seconds / plant.dt)):
        obs = plant.step((0.0, 0.0))
    return obs.sensed.pose[:2].copy()


def test_the_floor_is_inclined_and_gravity_vertical():
    plant = MujocoPlant(Terrain(slope=SLOPE))
    assert np.allclose(plant.model.opt.gravity, [0.0, 0.0, -9.81])
    assert np.allclose(plant.model.geom("floor").quat, floor_rotation(SLOPE))
    # the floor frame's downhill direction points down at the slope's angle
    rot = rotation_matrix(floor_rotation(SLOPE))
    h = SLOPE.downhill_heading
    d = np.array([math.cos(h), math.sin(h), 0.0])
    assert (rot @ d)[2] == pytest.approx(-math.sin(SLOPE.angle))


def test_both_plants_roll_downhill_at_the_same_rate():
    mujoco_way = rolled(MujocoPlant(Terrain(slope=SLOPE), torque_limit=math.inf))
    downhill = np.array([math.cos(SLOPE.downhill_heading), math.sin(SLOPE.downhill_heading)])
    for plant in (AnalyticPlant(slope=SLOPE, torque_limit=math.inf), FrictionPlant(Terrain(slope=SLOPE), torque_limit=math.inf)):
        analytic_way = rolled(plant)
        # the same distance downhill within 1 %; a rolling robot turns towards the fall line
        assert mujoco_way @ downhill == pytest.approx(analytic_way @ downhill, rel=0.01)
        assert np.linalg.norm(mujoco_way - analytic_way) < 0.01 * np.linalg.norm(analytic_way)


def test_a_patch_on_the_slope_sets_the_friction_only_under_a_wheel():
    patch = FrictionPatch((0.3, 0.6), (-2.0, 2.0), 0.3)
    terrain = Terrain(patches=(patch,), slope=Slope(angle=0.15, downhill_heading=0.0))
    plant = MujocoPlant(terrain, torque_limit=math.inf)
    plant.reset([0.0, 0.0, 0.0])
    rot = rotation_matrix(floor_rotation(terrain.slope))  # floor frame -> world
    wheels = [plant.model.geom(name).id for name in ("wheel_right", "wheel_left")]
    on, off = 0, 0
    for _ in range(1500):  # rolls down through the patch
        plant.step((0.0, 0.0))
        for contact in plant.data.contact[:plant.data.ncon]:
            if contact.geom2 not in wheels:
                continue
            wheel = wheels.index(contact.geom2)
            floor_point = rot.T @ contact.pos  # the contact point in the floor frame
            inside = patch.contains(floor_point[0], floor_point[1])
            expected = patch.friction if inside else terrain.floor_friction
            assert contact.friction[0] == pytest.approx(expected), floor_point
            assert abs(floor_point[2]) < 1e-3  # on the plane (within the sag)
            on, off = on + inside, off + (not inside)
    assert on > 100 and off > 100
