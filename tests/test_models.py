"""Every shipped MJCF file loads, steps 10 s under seeded random torques without MuJoCo warnings,
and holds the names the MuJoCo plant binds."""

import mujoco
import numpy as np
import pytest

from wmr_mj.resources import data_dir, model_path

MODEL_FILES = sorted(data_dir("models").glob("*.xml"))
SIMULATED_TIME = 10.0  # [s]
TORQUE_HOLD = 0.1  # [s] each random torque is held this long


def test_models_folder_is_not_empty():
    assert {p.name for p in MODEL_FILES} >= {"wmr.xml", "scene.xml"}


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_model_steps_ten_seconds_without_warnings(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(20240601)
    low, high = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    steps = int(round(SIMULATED_TIME / model.opt.timestep))
    hold = int(round(TORQUE_HOLD / model.opt.timestep))
    for k in range(steps):
        if k % hold == 0:
            data.ctrl[:] = rng.uniform(low, high)
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: int(n) for i, n in enumerate(data.warning.number) if n}
    assert warnings == {}
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_model_has_the_names_the_plant_binds(path):
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.joint("root").type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.body(model.joint("root").bodyid[0]).name == "base"
    for wheel in ("wheel_right", "wheel_left"):
        assert model.joint(wheel).type[0] == mujoco.mjtJoint.mjJNT_HINGE
        assert model.geom(wheel).type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert model.geom(wheel).priority[0] > 0  # beats the floor: the wheel sets the pair's friction
    assert model.geom("caster").priority[0] > model.geom("wheel_right").priority[0]
    assert [model.actuator(i).name for i in range(model.nu)] == ["right", "left"]
    for sensor in ("wheel_right_contact", "wheel_left_contact", "wheel_right_angle", "wheel_left_angle",
                   "wheel_right_rate", "wheel_left_rate", "M_position", "M_orientation", "M_velocity",
                   "M_angular_velocity"):
        assert model.sensor(sensor).id >= 0


def test_scene_is_the_default_model():
    assert model_path() == data_dir("models") / "scene.xml"
